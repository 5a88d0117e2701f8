# Thin front door. The stage graph and its parameters live in params.toml and pipeline/graph.py.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed-stamp
# Independent stages run side by side (2 cores: the reference machine).
JOBS   ?= 2

.PHONY: all test bench lint list check clean

all: $(STAMP)
	$(BIN)/python -m pipeline run all --jobs $(JOBS)

test: $(STAMP)
	$(BIN)/python -m pytest

bench: $(STAMP)
	$(BIN)/python -m pip install --quiet -e '.[dev,bench]'
	$(BIN)/python -m bench

lint: $(STAMP)
	$(BIN)/ruff check .

list: $(STAMP)
	$(BIN)/python -m pipeline list

check: $(STAMP)
	$(BIN)/python -m pipeline check

# The virtualenv is made on first use and re-installed whenever pyproject.toml changes.
$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

$(STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	touch $@

clean:
	rm -rf build reports/index.html reports/pages reports/figures reports/metrics.json reports/bench.json
	find . -name __pycache__ -not -path './$(VENV)/*' -prune -exec rm -rf {} +
