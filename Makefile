# ZeroDex: `make demo` runs the main job on the embedded default scene, `make test` runs the tests.
# Both create or reuse .venv and install whatever is missing (system packages too, as root).

PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.zerodex-installed
export MUJOCO_GL ?= egl
export PYOPENGL_PLATFORM ?= egl

.PHONY: demo test install bench clean

install: $(STAMP)

$(STAMP): pyproject.toml Makefile scripts/install-system-deps.sh
	@bash scripts/install-system-deps.sh
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[dev]'
	$(PY) -m pip install -q --no-deps robosuite==1.5.2
	-$(PY) -m pip install -q 'pycolmap>=3.10' || echo "pycolmap unavailable: the triangulation benchmark skips it"
	-$(PY) -m pip install -q 'rerun-sdk>=0.20' || echo "rerun-sdk unavailable: runs are written without a rerun recording"
	@touch $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/zerodex demo

test: $(STAMP)
	$(PY) -m pytest

bench: $(STAMP)
	$(VENV)/bin/zerodex bench triangulation

clean:
	rm -rf $(VENV) .pytest_cache .hypothesis
