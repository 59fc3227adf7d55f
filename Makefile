# The few targets people type. Every target installs what it needs first.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
HOST ?= 127.0.0.1
PORT ?= 8000
export OPENBLAS_NUM_THREADS ?= 1
export OMP_NUM_THREADS ?= 1
export MKL_NUM_THREADS ?= 1

.PHONY: viewer-assets install run test test-container test-qgis lint format pytest bench bench-planner bench-geo bench-service bench-experiment fuzz-api openapi clean

install: $(VENV)/.installed

$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[dev]'
	touch $@

# the viewer's and /docs' front-end assets: Leaflet and swagger-ui-dist from the npm registry (package-lock.json),
# copied with src/ into service/api/viewer/static/ (gitignored, served at /static); a no-op when up to date
VIEWER := service/api/viewer
install: viewer-assets
viewer-assets: $(VIEWER)/static/.built
$(VIEWER)/node_modules/.package-lock.json: $(VIEWER)/package-lock.json
	cd $(VIEWER) && npm ci --ignore-scripts --no-audit --no-fund --loglevel=error
$(VIEWER)/static/.built: $(VIEWER)/node_modules/.package-lock.json $(VIEWER)/build.mjs $(wildcard $(VIEWER)/src/*)
	node $(VIEWER)/build.mjs

run: install
	$(VENV)/bin/ergosar serve --host $(HOST) --port $(PORT)

test: install lint pytest

pytest: install
	$(PY) -m pytest

# builds the image with podman from a local Debian base (see ../shared/docs/container-testing.md)
test-container: install
	ERGOSAR_TEST_CONTAINER=1 $(PY) -m pytest -m container tests/service/test_container.py

# opt-in, like test-container: Debian's QGIS 3 (python3-qgis, installed when missing: minutes) loads a real
# job's GeoJSON, GeoPackage layers and information map, run by the system Python headless
test-qgis: install
	test -f /usr/lib/python3/dist-packages/qgis/core/__init__.py || { apt-get update -q && \
	  DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends python3-qgis; }
	$(PY) -m pytest -m qgis tests/qgis -s

lint: install
	$(VENV)/bin/ruff check planner geo service ergosar tests benchmarks
	$(VENV)/bin/ruff format --check planner geo service ergosar tests benchmarks
	$(VENV)/bin/mypy
	$(VENV)/bin/lint-imports

format: install
	$(VENV)/bin/ruff format planner geo service ergosar tests benchmarks
	$(VENV)/bin/ruff check --fix planner geo service ergosar tests benchmarks

# the whole set within ~15 minutes on 2 cores: the planner benchmark in its quick form
bench: install
	mkdir -p bench-results
	$(PY) benchmarks/bench_planner.py --quick --out bench-results/planner.md
	$(MAKE) bench-geo bench-service bench-experiment

bench-planner: install
	mkdir -p bench-results
	$(PY) benchmarks/bench_planner.py --out bench-results/planner.md

bench-geo: install
	mkdir -p bench-results
	$(PY) benchmarks/bench_geo.py --out bench-results/geo.md

bench-service: install
	mkdir -p bench-results
	$(PY) benchmarks/bench_service.py --out bench-results/service.md

bench-experiment: install
	mkdir -p bench-results
	$(PY) benchmarks/bench_experiment.py --out bench-results/experiment

# schemathesis for 120 s against a live server (every check, stateful); writes the section `fuzz` of docs/benchmarks.md
fuzz-api: install
	$(PY) benchmarks/fuzz_service.py --seconds 120

openapi: install
	$(VENV)/bin/ergosar openapi openapi/openapi.json

clean:
	rm -rf $(VENV) bench-results .pytest_cache .ruff_cache .mypy_cache
