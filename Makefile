# The few targets people type. Every target installs what it needs first.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
HOST ?= 127.0.0.1
PORT ?= 8000
export OPENBLAS_NUM_THREADS ?= 1
export OMP_NUM_THREADS ?= 1
export MKL_NUM_THREADS ?= 1

# The lock files (uv pip compile --generate-hashes, for CPython 3.11 on Linux x86_64): dev.txt is what
# make install and CI install, runtime.txt (the same versions, without the dev and plot extras) the image's.
LOCK_DEV := requirements/dev.txt
LOCK_RUNTIME := requirements/runtime.txt
LOCK_TARGET := --python-version 3.11 --python-platform x86_64-manylinux_2_28
UV_COMPILE = $(VENV)/bin/uv pip compile --quiet --generate-hashes $(LOCK_TARGET) --custom-compile-command 'make lock'
# the build backend (pyproject's [build-system] requires) is locked too: the project installs without isolation
BUILD_REQUIRES = $(PY) -c "import tomllib; print(*tomllib.load(open('pyproject.toml', 'rb'))['build-system']['requires'], sep='\n')"

.PHONY: viewer-assets install lock lock-upgrade base-image run test test-container test-qgis lint format pytest bench bench-planner bench-altitude bench-estimate bench-estimate-full check-mavsdk bench-geo bench-service bench-nogo bench-replan bench-patterns bench-bound bench-scale bench-faults bench-experiment bench-startup fuzz-api openapi clean

install: $(VENV)/.installed

# a changed lock makes a new venv, so nothing the lock no longer names is left in it
$(VENV)/.locked: $(LOCK_DEV)
	@$(PYTHON) -c 'import sys; sys.exit(0 if sys.version_info[:2] == (3, 11) else f"$(LOCK_DEV) is locked for CPython 3.11, $(PYTHON) is {sys.version.split()[0]}: make PYTHON=python3.11 ...")'
	rm -rf $(VENV)
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --require-hashes -r $(LOCK_DEV)
	touch $@

$(VENV)/.installed: $(VENV)/.locked pyproject.toml
	$(PY) -m pip install -q --no-deps --no-build-isolation -e .
	touch $@

# re-resolve after a change of pyproject's dependencies, keeping every pin that still fits;
# lock-upgrade takes the newest releases the ranges allow. Then commit requirements/ and run make install.
# An unchanged lock keeps its time stamp, so it does not make a new venv.
lock: $(VENV)/.locked
	cp -p $(LOCK_DEV) $(LOCK_DEV).before && cp -p $(LOCK_RUNTIME) $(LOCK_RUNTIME).before
	$(BUILD_REQUIRES) | $(UV_COMPILE) $(UPGRADE) pyproject.toml - --extra dev -o $(LOCK_DEV)
	$(BUILD_REQUIRES) | $(UV_COMPILE) pyproject.toml - -c $(LOCK_DEV) -o $(LOCK_RUNTIME)
	for f in $(LOCK_DEV) $(LOCK_RUNTIME); do cmp -s $$f $$f.before && touch -r $$f.before $$f; rm -f $$f.before; done

lock-upgrade:
	$(MAKE) lock UPGRADE=--upgrade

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

# the Debian base image the Dockerfiles start FROM, made locally with debootstrap when podman lacks it
base-image:
	bash docker/base-image.sh

# builds the images with podman, runs the image alone and docker/compose.yaml with podman-compose (minutes;
# not part of make test). Needs podman, runc and debootstrap: base-image installs them as root with apt-get.
# Image sizes and cold starts go into docs/benchmarks.md (section container).
test-container: install base-image
	mkdir -p bench-results
	rm -f bench-results/container.json
	ERGOSAR_CONTAINER_METRICS=bench-results/container.json $(PY) -m pytest -m container tests/service/test_container.py
	$(PY) benchmarks/report_container.py bench-results/container.json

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

# the full planner benchmark (~40 min): REF-GMM3, the basis against K, detection on synthetic maps and a real
# site, five seeds; writes the planner section of docs/benchmarks.md and docs/planner_pos.png
bench-planner: install
	mkdir -p bench-results
	$(PY) benchmarks/bench_planner.py --out bench-results/planner.md

bench-altitude: install
	mkdir -p bench-results
	$(PY) benchmarks/bench_altitude.py --out bench-results/altitude.md

# the planner's wall-time estimate against the wall time: quick sizes of four bench-planner sections
bench-estimate: install
	mkdir -p bench-results
	$(PY) benchmarks/bench_estimate.py --quick --out bench-results/estimate.md

# every problem of bench-planner (long); writes the estimate section of docs/benchmarks.md
bench-estimate-full: install
	mkdir -p bench-results
	$(PY) benchmarks/bench_estimate.py --out bench-results/estimate.md

# issue 12, planner side: no-go zones and return to base on the real-sized site (minutes); writes the
# nogo section of docs/benchmarks.md
bench-nogo: install
	mkdir -p bench-results
	$(PY) benchmarks/bench_nogo.py --out bench-results/nogo.md

# issue 24: the search loop on the real-sized site (second sortie, mid-mission re-plan; minutes); writes the
# replan section of docs/benchmarks.md
bench-replan: install
	mkdir -p bench-results
	$(PY) benchmarks/bench_replan.py --out bench-results/replan.md

# the IAMSAR patterns against the detection plan (~10 min): patterns section of docs/benchmarks.md
bench-patterns: install
	mkdir -p bench-results
	$(PY) benchmarks/bench_patterns.py --out bench-results/patterns.md

# detection plans against the capacity bound on other start zones and priors (~15 min): the bound table
bench-bound: install
	mkdir -p bench-results
	$(PY) benchmarks/bench_bound.py --out bench-results/bound.md

# teams of real size (~25 min, two locked runs): the cost against team size, 1 against 2 processes (local and
# Celery, Redis db 12), then the 24-robot job through the API; sections scale-* of docs/benchmarks.md
bench-scale: install
	mkdir -p bench-results
	flock /work/notes/bench.lock nice -n 0 $(PY) benchmarks/bench_scale.py --parts curve,speedup,celery --out bench-results/scale.md
	flock /work/notes/bench.lock nice -n 0 $(PY) benchmarks/bench_scale.py --parts api --out bench-results/scale-api.md

bench-geo: install
	mkdir -p bench-results
	$(PY) benchmarks/bench_geo.py --out bench-results/geo.md

# the flat-out load comes from wrk (Debian's package, installed when missing: a C load generator leaves the
# API the CPU that Python clients would take); about 25 minutes on 2 cores
bench-service: install
	command -v wrk >/dev/null || { apt-get update -q && DEBIAN_FRONTEND=noninteractive apt-get install -y -q wrk; }
	mkdir -p bench-results
	$(PY) benchmarks/bench_service.py --out bench-results/service.md

# faults under load in both modes (~5 min): 500 submissions from 32 clients while workers, the API, a private
# PostgreSQL and a private Redis are killed or restarted; writes the section faults of docs/benchmarks.md
bench-faults: install
	mkdir -p bench-results
	$(PY) benchmarks/bench_faults.py --out bench-results/faults.md

bench-experiment: install
	mkdir -p bench-results
	$(PY) benchmarks/bench_experiment.py --out bench-results/experiment

# import service.app and ergosar serve until its first /health 200, fresh processes (about a minute);
# BEFORE=<a source tree> measures a second tree in the same runs, interleaved
bench-startup: install
	mkdir -p bench-results
	$(PY) benchmarks/bench_startup.py $(if $(BEFORE),--before $(BEFORE)) --out bench-results/startup.md

# schemathesis for 120 s against a live server (every check, stateful); writes the section `fuzz` of docs/benchmarks.md
fuzz-api: install
	$(PY) benchmarks/fuzz_service.py --seconds 120

# opt-in: the WebODM example's QGroundControl plans imported by MAVSDK and uploaded over MAVLink to a MAVSDK
# autopilot (mission_raw_server), item by item; MAVSDK (PyPI, pinned) in a venv of its own (a minute);
# writes the section mavsdk of docs/benchmarks.md
MAVSDK_VENV := .venv-mavsdk
check-mavsdk: install
	test -x $(MAVSDK_VENV)/bin/python || $(PYTHON) -m venv $(MAVSDK_VENV)
	$(MAVSDK_VENV)/bin/pip install -q mavsdk==4.1.0
	mkdir -p bench-results
	$(VENV)/bin/ergosar plan-site --orthomosaic examples/webodm/orthophoto.tif \
	  --start-zones examples/webodm/start_zones.geojson --team examples/webodm/team.yaml \
	  --fill-value 255 --fill-tolerance 5 --grid 64 --max-iterations 30 --export plan --out bench-results/mavsdk-plan
	$(MAVSDK_VENV)/bin/python benchmarks/check_mavsdk.py bench-results/mavsdk-plan/plan-qgc.zip --out bench-results/mavsdk.md

openapi: install
	$(VENV)/bin/ergosar openapi openapi/openapi.json

clean:
	rm -rf $(VENV) $(MAVSDK_VENV) bench-results .pytest_cache .ruff_cache .mypy_cache
