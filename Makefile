# `make demo` and `make test` work on a fresh machine with only Python 3.11 and PyPI.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin

.PHONY: demo test lint bench clean

$(BIN)/gripwatch: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev,mdf,validation]'
	touch $(BIN)/gripwatch

demo: $(BIN)/gripwatch
	$(BIN)/gripwatch demo --out demo-output

test: $(BIN)/gripwatch
	$(BIN)/ruff check src tests $(wildcard benchmarks) validation
	$(BIN)/python -m pytest -q

lint: $(BIN)/gripwatch
	$(BIN)/ruff check src tests $(wildcard benchmarks) validation

bench: $(BIN)/gripwatch
	$(BIN)/python benchmarks/run.py

clean:
	rm -rf $(VENV) demo-output
