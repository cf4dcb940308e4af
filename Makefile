# quadfield: `make demo` reproduces the report into out/, `make test` runs the whole suite.
# Both create .venv and install everything they need on first use.

PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-stamp
export MPLBACKEND := Agg
export OPENBLAS_NUM_THREADS ?= 1

.PHONY: setup demo test lint bench clean

$(STAMP): pyproject.toml
	@$(PYTHON) -c 'import sys; sys.exit(0 if sys.version_info >= (3, 11) else "quadfield needs Python >= 3.11, found " + sys.version.split()[0])'
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev]'
	@touch $(STAMP)

setup: $(STAMP)

demo: setup
	$(VENV)/bin/quadfield paper --out out/paper
	$(VENV)/bin/quadfield run report-sim1 --out out/report-sim1

test: setup
	$(PY) -m pytest -n 2 --dist loadfile -q

lint: setup
	$(VENV)/bin/ruff format --check src tests benchmarks
	$(VENV)/bin/ruff check src tests benchmarks
	$(VENV)/bin/mypy

bench: setup
	$(PY) benchmarks/run.py

clean:
	rm -rf out .pytest_cache .ruff_cache .mypy_cache
	find src -name "*.nbi" -delete -o -name "*.nbc" -delete
	rm -rf "$${XDG_CACHE_HOME:-$$HOME/.cache}/quadfield"
