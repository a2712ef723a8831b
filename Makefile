# `make bench` and `make test` each set themselves up on a fresh clone (scripts/setup.sh, idempotent).
VENV ?= .venv
PY := $(VENV)/bin/python
export MUJOCO_GL ?= egl

.PHONY: setup lint test test-fast bench clean

setup:
	@bash scripts/setup.sh

lint: setup
	$(PY) -m ruff check .
	$(PY) -m mypy

test: setup
	$(PY) -m pytest -q

test-fast: setup
	$(PY) -m pytest -q -m "not slow"

bench: setup
	$(PY) -m pace_twin bench quick --out results/quick

clean:
	rm -rf $(VENV) results .pytest_cache
