# `make bench` and `make test` each set themselves up on a fresh clone (scripts/setup.sh, idempotent).
VENV ?= .venv
PY := $(VENV)/bin/python
export MUJOCO_GL ?= egl
# pytest-xdist workers for `make test` (`auto`: one a CPU core; `make test TEST_WORKERS=0` runs in one process).
# Whole files go to one worker (--dist loadfile), so each module-scoped fixture is built once.
TEST_WORKERS ?= auto

.PHONY: setup lint test test-fast bench clean

setup:
	@bash scripts/setup.sh

lint: setup
	$(PY) -m ruff check .

test: setup
	$(PY) -m pytest -q -n $(TEST_WORKERS) --dist loadfile

test-fast: setup
	$(PY) -m pytest -q -m "not slow"

bench: setup
	$(PY) -m pace_twin bench quick --out results/quick

clean:
	rm -rf $(VENV) results .pytest_cache
