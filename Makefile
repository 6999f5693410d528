# ZeST-Nav developer entry points. Two commands matter on a fresh machine:
#   make demo   — create .venv, install, run the main demo (writes into out/demo)
#   make test   — install the dev extras into .venv and run the whole test suite
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
PIP    := $(BIN)/python -m pip
STAMP_CORE  := $(VENV)/.stamp-core
STAMP_DEV   := $(VENV)/.stamp-dev
STAMP_BENCH := $(VENV)/.stamp-bench
PYTEST_ARGS ?=

.PHONY: help venv install dev demo test bench clean

help:
	@echo "make demo   - create .venv, install zestnav, run 'zest demo --out out/demo'"
	@echo "make test   - install dev extras into .venv and run the test suite"
	@echo "make bench  - install the reference tools (OctoMap, OMPL, torch + pytorch_mppi) and run benchmarks/"
	@echo "make clean  - remove .venv and build artefacts"

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(PIP) install --quiet --upgrade pip

$(STAMP_CORE): pyproject.toml | $(BIN)/python
	$(PIP) install --quiet -e .
	@touch $@

$(STAMP_DEV): pyproject.toml $(STAMP_CORE)
	$(PIP) install --quiet -e '.[dev]'
	@touch $@

$(STAMP_BENCH): pyproject.toml $(STAMP_DEV)
	$(PIP) install --quiet torch==2.13.0
	$(PIP) install --quiet -e '.[dev,bench]'
	@touch $@

venv install: $(STAMP_CORE)
dev: $(STAMP_DEV)

demo: $(STAMP_CORE)
	$(BIN)/zest demo --out out/demo

test: $(STAMP_DEV)
	$(BIN)/python -m pytest -n 2 $(PYTEST_ARGS)

bench: $(STAMP_BENCH)
	$(BIN)/python benchmarks/run_all.py

clean:
	rm -rf $(VENV) build dist src/*.egg-info .pytest_cache
