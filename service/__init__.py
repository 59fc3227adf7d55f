"""The HTTP service (OGC API - Processes style), job store and dispatch, settings, errors and the CLI."""
