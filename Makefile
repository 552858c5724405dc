# rubmap: every target bootstraps .venv from pyproject.toml the first time it is needed.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
CONFIG ?= friction.toml
SWEEP ?= friction
WORKERS ?=
SCHEDULER ?=
ARGS ?=

# A bare config name is looked up in sweeps/.
CONFIG_PATH := $(if $(findstring /,$(CONFIG)),$(CONFIG),sweeps/$(CONFIG))

.PHONY: help venv test sweep smoke bench figures paper mutants docs clean

help:
	@echo "make sweep CONFIG=friction.toml [WORKERS=N] [SCHEDULER=tcp://host:port] [ARGS=...]"
	@echo "make test | make smoke | make bench | make figures SWEEP=friction | make paper | make mutants | make docs"

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e ".[test]"
	touch $(STAMP)

venv: $(STAMP)

# One pytest worker per core (pytest-xdist): on 2 cores, from a cold compile cache, 252 s against 569 s in one.
test: $(STAMP)
	$(PY) -m pytest -q -n auto

sweep: $(STAMP)
	$(PY) -m engine sweep $(CONFIG_PATH) $(if $(WORKERS),--workers $(WORKERS)) $(if $(SCHEDULER),--scheduler $(SCHEDULER)) $(ARGS)

smoke: $(STAMP)
	$(PY) -m engine sweep sweeps/smoke.toml --force $(ARGS)

bench: $(STAMP)
	$(PY) -m engine.bench $(ARGS)

mutants: $(STAMP)
	$(PY) tests/mutants.py $(ARGS)

figures: $(STAMP)
	$(PY) -m engine plot results/$(SWEEP) $(ARGS)

paper: $(STAMP)
	$(PY) -m engine paper $(ARGS)

# The generated reference pages: docs/parameters.md and docs/columns.md.
docs: $(STAMP)
	$(PY) -m engine.reference --write docs

clean:
	rm -rf $(VENV) .pytest_cache
