# ergosar: the API (default command) and the Celery worker (`ergosar worker`), one image.
#
#   docker build -f docker/Dockerfile -t ergosar .
#   docker run -p 8000:8000 -v ergosar-data:/data ergosar              # embedded mode: SQLite + local workers
#   docker compose -f docker/compose.yaml up                           # distributed: PostgreSQL + Redis + workers
#
# The dependencies come from requirements/runtime.txt (exact versions, pip --require-hashes), the lock
# `make lock` writes for CPython 3.11 on Linux x86_64; the build context is what .dockerignore lets through.
# BASE_IMAGE: any Debian-based image with apt and Python 3.11 (Debian bookworm's own python3, the default, or
# python:3.11-slim). pip may be given an extra CA bundle as the build secret `pip-ca`:
#   podman build --secret id=pip-ca,src=/etc/ssl/certs/ca-certificates.crt -f docker/Dockerfile .
ARG BASE_IMAGE=debian:bookworm-slim
FROM ${BASE_IMAGE}

ENV DEBIAN_FRONTEND=noninteractive \
    PYTHONUNBUFFERED=1 \
    PYTHONDONTWRITEBYTECODE=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1 \
    OPENBLAS_NUM_THREADS=1 \
    OMP_NUM_THREADS=1 \
    MKL_NUM_THREADS=1 \
    GDAL_SKIP=VRT \
    GDAL_DISABLE_READDIR_ON_OPEN=EMPTY_DIR \
    ERGOSAR_DATA_DIR=/data \
    HOST=0.0.0.0 \
    PORT=8000 \
    PATH=/opt/venv/bin:$PATH

# Debian's python3 unless the base brings its own (python:3.11-slim); the lock is for 3.11 only
RUN if ! python3 -c 'import ensurepip, venv' 2>/dev/null; then \
      apt-get update \
      && apt-get install -y --no-install-recommends python3 python3-venv ca-certificates \
      && rm -rf /var/lib/apt/lists/*; \
    fi \
 && python3 -c 'import sys; v = sys.version_info[:2]; sys.exit(0 if v == (3, 11) else f"Python {v} in the base image: requirements/runtime.txt is locked for 3.11")' \
 && python3 -m venv /opt/venv

# dependencies first (a layer that survives code changes), exactly the locked versions and files
COPY requirements/runtime.txt /tmp/runtime.txt
RUN --mount=type=secret,id=pip-ca \
    if [ -s /run/secrets/pip-ca ]; then export PIP_CERT=/run/secrets/pip-ca; fi \
 && pip install --require-hashes --no-deps -r /tmp/runtime.txt \
 && rm /tmp/runtime.txt

# then the code (planner, geo, service, ergosar: whichever exist), installed without fetching anything; the
# viewer's and /docs' assets are package data built beforehand by `make viewer-assets` (make install does)
WORKDIR /app
COPY . ./
RUN if [ -d service/api/viewer ] && [ ! -f service/api/viewer/static/.built ]; then \
      echo "service/api/viewer/static/ is not built: run 'make viewer-assets' before building the image" >&2; \
      exit 1; \
    fi \
 && pip install --no-deps --no-build-isolation --no-index . \
 && rm -rf build *.egg-info \
 && useradd --system --uid 10001 --home-dir /data ergosar \
 && mkdir -p /data && chown ergosar /data

USER ergosar
VOLUME ["/data"]
EXPOSE 8000
# the API answers on $HOST:$PORT (default 0.0.0.0:8000); the health check follows $PORT
HEALTHCHECK --interval=15s --timeout=5s --start-period=20s \
  CMD ["python3", "-c", "import os, sys, urllib.request as u; u.urlopen(f'http://127.0.0.1:{os.environ[\"PORT\"]}/health', timeout=4); sys.exit(0)"]
CMD ["sh", "-c", "exec ergosar serve --host \"$HOST\" --port \"$PORT\""]
