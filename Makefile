# pilotmodel: two commands on a fresh Debian machine with python3.
#   make demo   set up (venv, packages, ngspice) and run the main job -> out/demo/
#   make test   set up and run ruff, the import-linter contracts, mypy and the pytest suite
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
SUDO := $(shell [ "$$(id -u)" = 0 ] || echo sudo)

.PHONY: setup demo test lint clean bench ngspice octave cc chromium docs docs-html fuzz

setup: $(STAMP) ngspice octave cc

$(STAMP): pyproject.toml
	@echo "== setting up $(VENV)"
	@$(PYTHON) -m venv --help >/dev/null 2>&1 || { $(SUDO) apt-get update && $(SUDO) apt-get install -y python3-venv; }
	@[ -x $(PY) ] || $(PYTHON) -m venv $(VENV) || { $(SUDO) apt-get update && $(SUDO) apt-get install -y python3-venv && $(PYTHON) -m venv $(VENV); }
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[all,test,docs]'
	@touch $(STAMP)

# System programs, from apt when missing: ngspice (circuits, demo) and chromium (the report's
# screenshot test).  Run once, as root or through sudo.
ngspice:
	@command -v ngspice >/dev/null 2>&1 || { echo "== installing ngspice (apt)"; \
	  $(SUDO) apt-get update -qq && DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y -qq ngspice >/dev/null; }

# GNU Octave and its control package (the export's MATLAB/Octave script is run by the tests).
octave:
	@{ command -v octave-cli && dpkg -s octave-control; } >/dev/null 2>&1 || \
	  { echo "== installing octave, octave-control (apt)"; $(SUDO) apt-get update -qq && \
	  DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y -qq --no-install-recommends octave octave-control >/dev/null; }

# A C compiler and binutils (the export's C code and FMU are compiled and inspected by the tests).
cc:
	@{ command -v cc && command -v nm; } >/dev/null 2>&1 || { echo "== installing gcc (apt)"; \
	  $(SUDO) apt-get update -qq && DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y -qq gcc libc6-dev binutils >/dev/null; }

chromium:
	@command -v chromium >/dev/null 2>&1 || { echo "== installing chromium (apt)"; \
	  $(SUDO) apt-get update -qq && DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y -qq chromium >/dev/null; }

demo:
	@start=$$(date +%s); $(MAKE) --no-print-directory setup; \
	setup=$$(( $$(date +%s) - start )); echo "== set-up took $$setup s"; \
	$(VENV)/bin/pilotmodel demo --out out/demo --setup-seconds $$setup

lint: $(STAMP)
	$(VENV)/bin/ruff check src tests benchmarks
	$(VENV)/bin/lint-imports
	$(VENV)/bin/mypy src

test: setup chromium lint docs-html
	$(PY) -m pytest -q -p no:cacheprovider tests

# The documentation site (docs/_build/html): API reference, user guide, and the gallery, whose
# examples run during the build.  Warnings are errors; the docstring examples run as doctests
# (`make test` runs those with the rest of the suite, so it needs only docs-html).
docs: docs-html
	$(PY) -m pytest -q -p no:cacheprovider tests/test_doctests.py

docs-html: setup
	$(VENV)/bin/sphinx-build -W --keep-going -q -b html docs docs/_build/html

bench: setup
	$(PY) benchmarks/run_all.py

# The long fuzzing run (`make test` runs a short, derandomized one): the hypothesis fuzzers with
# 20 times the examples, random draws, then a survey that lists every distinct problem it meets
# (out/fuzz-survey.md; exit status 1 when there is one).  About an hour on 2 cores.
fuzz: setup
	@mkdir -p out
	$(PY) -m tests.fuzz.survey --examples 200 --out out/fuzz-survey.md; s1=$$?; \
	PILOTMODEL_FUZZ_SCALE=20 CI= $(PY) -m pytest -q -p no:cacheprovider tests/fuzz tests/io/test_fuzz.py; \
	s2=$$?; exit $$(( s1 | s2 ))

clean:
	rm -rf $(VENV) out .pytest_cache .ruff_cache .mypy_cache
