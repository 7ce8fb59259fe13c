# fluidhand: every target creates .venv and installs what it needs by itself.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: demo test bench demos clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e ".[test,cluster]"
	touch $(STAMP)

## demo: imitate the bundled hand photo (results in out/)
demo: $(STAMP)
	$(PY) -m pipeline imitate data/hands/asl_9_ok.jpg --out out/asl_9_ok

## test: the whole test suite (unit, physics validation, CLI, doctests)
test: $(STAMP)
	$(PY) -m pytest tests pipeline

## demos: the paper's experiments (Figs. 4, 5-7, 8)
demos: $(STAMP)
	for d in fig4_flow fig5_7_branch fig8_converge; do $(PY) demos/$$d.py --out out/demos || exit 1; done

## bench: SPH throughput table
bench: $(STAMP)
	$(PY) benchmarks/bench_sph.py

clean:
	rm -rf $(VENV) out .pytest_cache
