# fluidhand: every target creates .venv and installs what it needs by itself.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

MODELS := data/models/mediapipe/.installed

.PHONY: demo test bench demos clean browser bench-pysph models mediapipe-venv

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e ".[test,cluster]"
	touch $(STAMP)

## models: MediaPipe's four hand networks (Apache-2.0) out of the mediapipe==0.10.21 wheel, checked by
## sha256, into data/models/mediapipe (never committed; without them vision uses the project's own networks)
$(MODELS): $(STAMP) pipeline/vision/landmarks/models.py
	$(PY) -m pipeline.vision.landmarks.install && touch $(MODELS) || \
	  echo "note: the MediaPipe hand models could not be installed; vision falls back to the project's own networks"
models: $(MODELS)

## mediapipe-venv: MediaPipe's own runtime with its own pins, the anchor the landmark route is checked
## against (tests/test_landmarks_mediapipe.py skips without it)
mediapipe-venv:
	@test -f .venv-mediapipe/.installed || { \
	  $(PYTHON) -m venv .venv-mediapipe && \
	  .venv-mediapipe/bin/python -m pip install -q --upgrade pip && \
	  .venv-mediapipe/bin/python -m pip install -q "mediapipe==0.10.21" && \
	  touch .venv-mediapipe/.installed; } || \
	  echo "note: MediaPipe's runtime could not be installed; tests/test_landmarks_mediapipe.py will skip"

## demo: imitate the bundled OK-sign photo with the field controller (results in out/asl_9_ok_ring/)
demo: $(STAMP) $(MODELS)
	$(PY) -m pipeline imitate data/hands/asl_9_ok_ring.jpg --out out/asl_9_ok_ring

## browser: Debian's chromium for the gallery test, installed when missing (as root, with apt-get);
## where it cannot be installed the browser test skips and says why
browser:
	@command -v chromium >/dev/null 2>&1 || command -v chromium-browser >/dev/null 2>&1 || \
	  { [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1 && \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null; } || \
	  echo "note: chromium could not be installed; tests/test_gallery_browser.py will skip"

## test: the whole test suite (unit, physics validation, CLI, batch, reliability, browser, doctests)
test: $(STAMP) $(MODELS) browser mediapipe-venv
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
