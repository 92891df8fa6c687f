# Everything a fresh machine (Python >= 3.11, pip, make, git) needs: `make bench`, `make test`.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
# solve processes, one per core
WORKERS ?= $(shell nproc 2>/dev/null || echo 2)
# pytest-xdist processes of make test, one per core up to 4 (0: the tests in this process,
# in order); a module's tests stay in one process (--dist loadscope: its module fixtures
# made once). Each process takes about 0.5 GB, and beyond 4 the longest modules set the time.
TEST_JOBS ?= $(shell n=$(WORKERS); echo $$(( n < 4 ? n : 4 )))

.PHONY: bench test test-fast lint typecheck format benchmark reference placo-env clean

$(STAMP): pyproject.toml constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -c constraints.txt -e '.[test]'
	$(BIN)/python -c "from ikbench.methods.framework.warmup import warm_up; print(f'ikbench: compiled kernels ready in {warm_up():.1f} s')"  # numba kernels into the user cache
	touch $(STAMP)

bench: $(STAMP)  ## the default benchmark suite -> reports/latest/
	$(BIN)/ikbench run --workers $(WORKERS)

test: $(STAMP)  ## lint, format check and the test suite (benchmarks run once each as smoke tests)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/python tools/typecheck.py
	$(BIN)/python -m pytest -n $(TEST_JOBS) --dist loadscope

# The unit tier: no test marked slow, browser or distributed (docs/testing.md).
FAST_TIER := not slow and not browser and not distributed

test-fast: $(STAMP)  ## the inner loop, under a minute: lint, format check and the unit tier
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/python -m pytest -q -m "$(FAST_TIER)"

# placo's own environment under the user cache (its pins conflict with ours; docs/peers.md)
placo-env: $(STAMP)  ## create or update the placo environment (ikbench env create placo)
	$(BIN)/ikbench env create placo

reference: $(STAMP) placo-env  ## refresh the shipped reference data, then the committed reference report
	$(BIN)/ikbench reference-data --workers $(WORKERS)
	$(BIN)/ikbench run --workers $(WORKERS) --out reports/reference

benchmark: $(STAMP)  ## pytest-benchmark timing runs
	$(BIN)/python -m pytest tests/benchmarks --benchmark-only

lint: $(STAMP)
	$(BIN)/ruff check .

typecheck: $(STAMP)  ## mypy on the package as installed (ikbench.bench, ...)
	$(BIN)/python tools/typecheck.py

format: $(STAMP)
	$(BIN)/ruff format .
	$(BIN)/ruff check --fix .

clean:
	rm -rf $(VENV) reports/latest .pytest_cache .ruff_cache
