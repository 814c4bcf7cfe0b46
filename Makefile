# Two commands do all the set-up on a fresh machine with Python 3.11: `make reproduce` and `make test`.
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
OUT    ?= results

.PHONY: reproduce test explore docs docs-check bench bench-batched bench-long exactness clean

$(BIN)/activate:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(VENV)/.installed: pyproject.toml | $(BIN)/activate
	$(BIN)/python -m pip install --quiet -e .
	touch $@

$(VENV)/.installed-test: pyproject.toml | $(BIN)/activate
	$(BIN)/python -m pip install --quiet -e ".[test,docs]"
	touch $@ $(VENV)/.installed

reproduce: $(VENV)/.installed
	$(BIN)/boundtrack reproduce --out $(OUT)/reproduce

test: $(VENV)/.installed-test
	$(BIN)/ruff check src tests benchmarks tools
	$(BIN)/lint-imports
	$(BIN)/mypy
	$(MAKE) --no-print-directory docs-check
	MPLBACKEND=Agg $(BIN)/python -m pytest

# Property tests from a fresh random seed (CI's are derandomized): keep each failure found as an @example.
explore: $(VENV)/.installed-test
	MPLBACKEND=Agg HYPOTHESIS_PROFILE=explore $(BIN)/python -m pytest -m "not slow" -q --ignore=tests/test_ros2.py $(ARGS)

# The documentation site (mkdocs.yml): strict, so a broken link or anchor, or a docstring griffe cannot parse,
# fails it. No --quiet: it hides the warnings that strict mode counts.
docs: $(VENV)/.installed-test
	MPLBACKEND=Agg NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict --site-dir site

docs-check: $(VENV)/.installed-test
	MPLBACKEND=Agg NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict --site-dir $(VENV)/site-check

bench: $(VENV)/.installed-test
	$(BIN)/python benchmarks/run.py

# The batched closed loop: robot-samples/s for 1..10^5 robots, the scalar loop, a 10^4-run sweep.
bench-batched: $(VENV)/.installed-test
	$(BIN)/python benchmarks/bench_batched.py

# A 10^6-row reference through `boundtrack run` (CSV, CSV with figures, Parquet): wall, CPU, peak RSS.
bench-long: $(VENV)/.installed-test
	MPLBACKEND=Agg $(BIN)/python benchmarks/bench_long.py

# The exact gain solver against SLSQP and a grid on 10^5 random instances of every status (1-3 h on 2 cores).
exactness: $(VENV)/.installed-test
	$(BIN)/python benchmarks/exactness.py --per-status 100000 --workers 2

clean:
	rm -rf $(VENV) $(OUT) site
