# Thin front door. The stage graph and its parameters live in params.toml and pipeline/graph.py.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed-stamp
# Independent stages run side by side (2 cores: the reference machine).
JOBS   ?= 2

.PHONY: all test bench lint list check clean boolnet-full closed-loop-full view dagger-full \
        people-full boolnet-follow-full boolnet-reeval-full

all: $(STAMP)
	$(BIN)/python -m pipeline run all --jobs $(JOBS)

# The suite on $(JOBS) worker processes (pytest-xdist); `make test JOBS=1` runs it in one.
test: $(STAMP)
	$(BIN)/python -m pytest -n $(JOBS)

bench: $(STAMP)
	$(BIN)/python -m pip install --quiet -e '.[dev,bench]'
	$(BIN)/python -m bench

# The published Boolean-network sweep (50 runs x 30 tests per process, bias and re-evaluation
# setting): params.toml with [boolnet_sweep] preset = "full", in a git-ignored copy.
boolnet-full: $(STAMP)
	sed 's/^preset = "reduced"/preset = "full"/' params.toml > params.boolnet-full.toml
	$(BIN)/python -m pipeline --params params.boolnet-full.toml run boolnet_sweep

# Robot following at the published size (50 runs x 60 tests per variant, process and bias):
# params.toml with [boolnet_follow] preset = "full", in a git-ignored copy.
boolnet-follow-full: $(STAMP)
	sed '/^\[boolnet_follow\]/,/^\[/ s/^preset = "reduced"/preset = "full"/' params.toml > params.boolnet-follow-full.toml
	$(BIN)/python -m pipeline --params params.boolnet-follow-full.toml run boolnet_follow

# The champion re-evaluation protocol at Braccini et al.'s size (N = 100, p = 0.79, 100 runs x
# 1,200 tests per setting): [boolnet_reeval] preset = "full", in a git-ignored copy.
boolnet-reeval-full: $(STAMP)
	sed '/^\[boolnet_reeval\]/,/^\[/ s/^preset = "reduced"/preset = "full"/' params.toml > params.boolnet-reeval-full.toml
	$(BIN)/python -m pipeline --params params.boolnet-reeval-full.toml run boolnet_reeval

# The closed loop at full size (20 held-out rooms x 5 starts, 400 s; see params.toml
# [replay_closed_loop.full]) from the models of the last `make all` -> build/closed_loop_full.json
closed-loop-full: $(STAMP)
	$(BIN)/python -m pipeline.closed_loop_full

# A recording in the project's own rerun viewer (a recording opens only in the viewer of the
# same rerun version): `make view` (the Intel log) or `make view REC=NAME` for
# reports/recordings/NAME.rrd. Without a display, prints the command to run where there is one.
REC ?= intel
view: $(STAMP)
	@f=reports/recordings/$(REC).rrd; \
	if [ ! -f "$$f" ]; then echo "no $$f: run 'make all' (recordings: $$(ls reports/recordings 2>/dev/null | sed 's/\.rrd$$//' | head -5 | tr '\n' ' ')...)"; exit 1; fi; \
	if [ -n "$$DISPLAY$$WAYLAND_DISPLAY" ]; then $(BIN)/rerun "$$f"; \
	else echo "no display here; open it with: $(BIN)/rerun $$f"; fi

# DAgger ([dagger.full] in params.toml) and the people closed loop ([replay_people.full]) at
# full size, from the inputs of the last `make all` -> build/full/
dagger-full: $(STAMP)
	$(BIN)/python -m pipeline.full_size dagger

people-full: $(STAMP)
	$(BIN)/python -m pipeline.full_size replay_people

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
	rm -rf build params.boolnet-full.toml params.boolnet-follow-full.toml params.boolnet-reeval-full.toml
	# Everything the pipeline wrote under reports/ (recordings included), not the committed files.
	find reports -mindepth 1 -maxdepth 1 ! -name baseline.json ! -name targets.toml -exec rm -rf {} +
	find . -name __pycache__ -not -path './$(VENV)/*' -prune -exec rm -rf {} +
