# ZeroDex: `make demo` runs one whole task on the embedded default scene (simulated VLM), `make test` runs the tests.
# Both create or reuse .venv and install whatever is missing (system packages too, as root).

PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.zerodex-installed
export MUJOCO_GL ?= egl
export PYOPENGL_PLATFORM ?= egl

.PHONY: demo test install bench clean lock

install: $(STAMP)

# Every dependency, direct or transitive, comes from requirements.lock at an exact version and hash
# (CPython 3.11, Linux x86_64); the package itself is installed editable without resolving anything.
$(STAMP): pyproject.toml requirements.lock requirements-data.lock Makefile scripts/install-system-deps.sh
	@bash scripts/install-system-deps.sh
	@bash scripts/check-python.sh $(PYTHON)
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --require-hashes --no-deps -r requirements.lock
	$(PY) -m pip install -q --require-hashes --no-deps -r requirements-data.lock
	$(PY) -m pip install -q --no-deps --no-build-isolation -e .
	@touch $(STAMP)

# Refresh the lock deliberately: resolve pyproject.toml (all extras) and the build tools anew, today.
lock: $(STAMP)
	$(VENV)/bin/uv pip compile pyproject.toml requirements-build.in --all-extras \
		--python-version 3.11 --python-platform x86_64-manylinux_2_28 --generate-hashes \
		--custom-compile-command "make lock" -o requirements.lock

demo: $(STAMP)
	$(VENV)/bin/zerodex run --seed 5 --out runs/demo-task

test: $(STAMP)
	$(PY) -m pytest

bench: $(STAMP)
	$(VENV)/bin/zerodex bench triangulation

clean:
	rm -rf $(VENV) .pytest_cache .hypothesis
