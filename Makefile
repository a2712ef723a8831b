# `make bench` and `make test` each set themselves up on a fresh clone (scripts/setup.sh, idempotent).
VENV ?= .venv
PY := $(VENV)/bin/python
export MUJOCO_GL ?= egl
# pytest-xdist workers for `make test`: 0 runs in one process (the default: with workers,
# tests/test_bench_suites.py::test_ray_and_the_local_pool_give_identical_tables failed in 3 of 4 runs, cause not
# found; benchmarks/RESULTS.md); `make test TEST_WORKERS=auto` uses one a CPU core. Whole files go to one worker
# (--dist loadfile), so each module-scoped fixture is built once.
TEST_WORKERS ?= 0

.PHONY: setup lint test test-fast bench clean

setup:
	@bash scripts/setup.sh

lint: setup
	$(PY) -m ruff check .
	$(PY) -m mypy

test: setup
	$(PY) -m pytest -q -n $(TEST_WORKERS) --dist loadfile

test-fast: setup
	$(PY) -m pytest -q -m "not slow"

bench: setup
	$(PY) -m pace_twin bench quick --out results/quick

clean:
	rm -rf $(VENV) results .pytest_cache
