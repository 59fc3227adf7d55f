"""ergosar, the application: the ``ergosar`` command line and the paper's experiments around the layers.

The layers are ``planner`` (the optimiser), ``geo`` (rasters, polygons, georeference, exports) and
``service`` (the HTTP API, jobs and workers); this package wires them for people at a terminal:
:mod:`ergosar.cli` (one module per command) and :mod:`ergosar.experiments` (the start-location protocol of
Rao et al. on synthetic and real maps). Nothing in the layers imports it.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("ergosar")
except PackageNotFoundError:  # pragma: no cover - running from a tree that was never installed
    __version__ = "0+unknown"

__all__ = ["__version__"]
