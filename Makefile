# The README's two commands: `make demo` (main job) and `make test` (lint, types, test suite).
# Each sets up .venv on first use (pip with constraints.txt pinning the CPU torch build);
# reruns skip the install while pyproject.toml and constraints.txt are unchanged.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: demo test lint bench setup clean

setup: $(STAMP)

$(STAMP): pyproject.toml constraints.txt
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -c constraints.txt -e '.[dev]'
	touch $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/uav-harness demo

# CI (.ci/run) runs `make test` on a clean clone: lint and types first (fail fast), then pytest.
test: lint
	$(PY) -m pytest -q

# Lint and types (config in pyproject.toml, pins in constraints.txt): ruff format --check and
# ruff check on harness/ and tests/, mypy on harness/. `make test` runs this first.
lint: $(STAMP)
	$(VENV)/bin/ruff format --check harness tests
	$(VENV)/bin/ruff check harness tests
	$(VENV)/bin/mypy

bench: $(STAMP)
	$(VENV)/bin/uav-harness bench env --json

clean:
	rm -rf $(VENV) .pytest_cache
