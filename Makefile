# `make bench` and `make test` each set themselves up on a fresh clone (scripts/setup.sh, idempotent).
VENV ?= .venv
PY := $(VENV)/bin/python
export MUJOCO_GL ?= egl
# pytest-xdist workers for `make test` and `make test-fast`: one a CPU core (auto, the default);
# `make test TEST_WORKERS=0` runs in one process. Whole groups go to one worker (--dist loadgroup): a group is
# a file, so each module-scoped fixture is built once, or the tests sharing one Ray instance; the groups with
# the most `slow` tests first (tests/conftest.py groups and orders them; --no-loadscope-reorder keeps that order).
TEST_WORKERS ?= auto

.PHONY: setup lint test test-fast bench clean

setup:
	@bash scripts/setup.sh

lint: setup
	$(PY) -m ruff check .
	$(PY) -m mypy

test: setup
	$(PY) -m pytest -q -n $(TEST_WORKERS) --dist loadgroup --no-loadscope-reorder

test-fast: setup
	$(PY) -m pytest -q -m "not slow" -n $(TEST_WORKERS) --dist loadgroup --no-loadscope-reorder

bench: setup
	$(PY) -m pace_twin bench quick --out results/quick

clean:
	rm -rf $(VENV) results .pytest_cache
