# ergosar: the API (default command) and the Celery worker (`ergosar worker`), one image.
#
#   docker build -f docker/Dockerfile -t ergosar .
#   docker run -p 8000:8000 -v ergosar-data:/data ergosar              # embedded mode: SQLite + local workers
#   docker compose -f docker/compose.yaml up                           # distributed: PostgreSQL + Redis + workers
#
# BASE_IMAGE: any Debian-based image with apt (default Debian's own python3, 3.11 on bookworm); a deployment
# may pass python:3.11-slim. An extra CA bundle for pip can be dropped in the build context as
# docker/extra-ca.crt (never committed).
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
    PATH=/opt/venv/bin:$PATH

RUN apt-get update \
 && apt-get install -y --no-install-recommends python3 python3-venv ca-certificates \
 && rm -rf /var/lib/apt/lists/* \
 && python3 -m venv /opt/venv

WORKDIR /app
COPY docker/ /tmp/docker/
COPY pyproject.toml ./
# dependencies first (a layer that survives code changes), then the code itself
RUN if [ -f /tmp/docker/extra-ca.crt ]; then export PIP_CERT=/tmp/docker/extra-ca.crt; fi \
 && mkdir -p planner geo service ergosar \
 && touch planner/__init__.py geo/__init__.py service/__init__.py ergosar/__init__.py \
 && { test -f README.md || printf '# ergosar\n' > README.md; } \
 && pip install --upgrade pip \
 && pip install . \
 && pip uninstall -y ergosar \
 && rm -rf planner geo service ergosar build *.egg-info
COPY planner ./planner
COPY geo ./geo
COPY service ./service
COPY ergosar ./ergosar
RUN if [ -f /tmp/docker/extra-ca.crt ]; then export PIP_CERT=/tmp/docker/extra-ca.crt; fi \
 && pip install --no-deps . \
 && rm -rf /tmp/docker build *.egg-info \
 && useradd --system --uid 10001 --home-dir /data ergosar \
 && mkdir -p /data && chown ergosar /data

USER ergosar
VOLUME ["/data"]
EXPOSE 8000
HEALTHCHECK --interval=15s --timeout=5s --start-period=20s \
  CMD python3 -c "import sys, urllib.request; sys.exit(urllib.request.urlopen('http://127.0.0.1:8000/health').status != 200)"
CMD ["ergosar", "serve", "--host", "0.0.0.0", "--port", "8000"]
