# Thin front door. The stage graph and its parameters live in params.toml and pipeline/graph.py.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed-stamp

.PHONY: all test bench lint list check clean closed-loop-full

all: $(STAMP)
	$(BIN)/python -m pipeline run all

test: $(STAMP)
	$(BIN)/python -m pytest

bench: $(STAMP)
	$(BIN)/python -m pip install --quiet -e '.[dev,bench]'
	$(BIN)/python -m bench

# The closed loop at full size (20 held-out rooms x 5 starts, 400 s; see params.toml
# [replay_closed_loop.full]) from the models of the last `make all` -> build/closed_loop_full.json
closed-loop-full: $(STAMP)
	$(BIN)/python -m stages.replay_closed_loop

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
	rm -rf build reports/index.html reports/figures reports/metrics.json reports/bench.json
	find . -name __pycache__ -not -path './$(VENV)/*' -prune -exec rm -rf {} +
