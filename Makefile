# E-StopMotion developer commands. `make demo` and `make test` work on a fresh machine.
SHELL := /bin/bash
PY313 ?= $(shell PYENV_VERSION=3.13.0 pyenv which python 2>/dev/null || command -v python3.13)
PY311 ?= $(shell PYENV_VERSION=3.11.7 pyenv which python 2>/dev/null || command -v python3.11)
VENV52 := .venv/bpy52
VENV45 := .venv/bpy45
PYTEST_ARGS ?=

.PHONY: setup test demo bench bench-nricp bench-camera bench-recon extension clean
setup: $(VENV52)/.installed $(VENV45)/.installed

$(VENV52)/.installed: requirements/bpy52.txt
	test -n "$(PY313)" || { echo "Python 3.13 not found (pyenv 3.13.0 or python3.13)"; exit 1; }
	$(PY313) -m venv $(VENV52)
	$(VENV52)/bin/pip install --quiet -r $<
	touch $@

$(VENV45)/.installed: requirements/bpy45.txt
	test -n "$(PY311)" || { echo "Python 3.11 not found (pyenv 3.11.7 or python3.11)"; exit 1; }
	$(PY311) -m venv $(VENV45)
	$(VENV45)/bin/pip install --quiet -r $<
	touch $@

# dist/estopmotion-<version>-<blender line>-<platform>.zip: blender4.5 (Python 3.11 wheels) and
# blender5 (Python 3.13 wheels), each for linux-x64, windows-x64 and macos-arm64, built and
# validated by Blender's own extension tool.
extension: $(VENV52)/.installed
	$(VENV52)/bin/python scripts/build_extension.py

# The whole suite against Blender 5.2 (Python 3.13) and Blender 4.5 (Python 3.11). The two
# installs and the zips are mostly downloads and unpacking: side by side they take half the time.
test:
	$(MAKE) --no-print-directory -j3 setup extension
	$(VENV52)/bin/python -m pytest -q --durations=15 $(PYTEST_ARGS) tests
	$(VENV45)/bin/python -m pytest -q --durations=15 $(PYTEST_ARGS) tests

# The whole job, headless, on the built-in character: booth photos of three key poses to a
# composited shot (out/demo.blend, out/shot/####.png, out/demo.png, out/summary.json).
demo: $(VENV52)/.installed
	$(VENV52)/bin/python scripts/demo.py --output out

bench: $(VENV52)/.installed
	$(VENV52)/bin/python scripts/bench_arap.py

bench-camera: $(VENV52)/.installed
	$(VENV52)/bin/python scripts/bench_camera.py

bench-recon: $(VENV52)/.installed
	$(VENV52)/bin/python scripts/bench_recon.py
	$(VENV52)/bin/python scripts/bench_recon.py --memory

bench-nricp: $(VENV52)/.installed
	$(VENV52)/bin/pip install --quiet -r requirements/bench.txt
	$(VENV52)/bin/python scripts/bench_nricp.py
	$(VENV52)/bin/python scripts/bench_nricp.py --memory

clean:
	rm -rf dist out wheels build
