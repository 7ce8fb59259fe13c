# fluidhand: every target creates .venv and installs what it needs by itself.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: demo test bench demos clean browser bench-pysph

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e ".[test,cluster]"
	touch $(STAMP)

## demo: imitate the bundled OK-sign photo with the field controller (results in out/asl_9_ok_ring/)
demo: $(STAMP)
	$(PY) -m pipeline imitate data/hands/asl_9_ok_ring.jpg --out out/asl_9_ok_ring

## browser: Debian's chromium for the gallery test, installed when missing (as root, with apt-get);
## where it cannot be installed the browser test skips and says why
browser:
	@command -v chromium >/dev/null 2>&1 || command -v chromium-browser >/dev/null 2>&1 || \
	  { [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1 && \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null; } || \
	  echo "note: chromium could not be installed; tests/test_gallery_browser.py will skip"

## test: the whole test suite (unit, physics validation, CLI, batch, reliability, browser, doctests)
test: $(STAMP) browser
	$(PY) -m pytest -n auto --dist worksteal tests pipeline training/detector_table.py

## demos: the paper's experiments (Figs. 4, 5-7, 8)
demos: $(STAMP)
	for d in fig4_flow fig5_7_branch fig8_converge; do $(PY) demos/$$d.py --out out/demos || exit 1; done

## bench: SPH throughput table
bench: $(STAMP)
	$(PY) benchmarks/bench_sph.py

## bench-pysph: PySPH 1.0b2 built from its sdist in .venv-pysph (once, about 3-6 minutes), then
## fluidhand and PySPH side by side on the same scene (table 3 of benchmarks/bench_sph.py)
bench-pysph: $(STAMP)
	@test -f .venv-pysph/.installed || { \
	  $(PYTHON) -m venv .venv-pysph && \
	  .venv-pysph/bin/python -m pip install -q --upgrade pip && \
	  .venv-pysph/bin/python -m pip install -q --no-binary pysph "pysph==1.0b2" && \
	  touch .venv-pysph/.installed; }
	$(PY) benchmarks/bench_sph.py --pysph-only

clean:
	rm -rf $(VENV) out .pytest_cache
