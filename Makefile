# founder-gym: `make demo` and `make test` set up .venv in the repo root when needed, then run.
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.founder-gym-installed
# The tests also cover the optional Ray backend; `make demo` does not need it.
TEST_STAMP := $(VENV)/.founder-gym-test-extras
# The CPU wheel of torch lies on this machine's disk; install it before anything that needs
# torch, or pip resolves a multi-GB CUDA build.
TORCH := torch==2.13.0
export MUJOCO_GL ?= egl

.PHONY: setup demo test lint format clean

$(STAMP): pyproject.toml scripts/system_deps.sh
	bash scripts/system_deps.sh
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q "$(TORCH)"
	$(PY) -m pip install -q -e ".[dev,vlm,serve]"
	touch $(STAMP)

# The tests also drive the serve page in headless Chromium (Debian's chromium + driver).
$(TEST_STAMP): $(STAMP)
	bash scripts/system_deps.sh --browser
	$(PY) -m pip install -q -e ".[dev,vlm,serve,distributed]"
	touch $(TEST_STAMP)

setup: $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/founder-gym demo

lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

test: lint $(TEST_STAMP)
	$(PY) -m pytest -n 2 --dist loadfile -q --durations=15

format: $(STAMP)
	$(VENV)/bin/ruff check --fix .
	$(VENV)/bin/ruff format .

clean:
	rm -rf $(VENV) runs .pytest_cache .ruff_cache
