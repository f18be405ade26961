# jaxclutter: one-command set-up. Needs only python3 (>= 3.11) with venv and pip, and PyPI.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
PIP := $(PY) -m pip
OUT ?= runs/reproduce

.PHONY: run test bench install install-test browser wheel-check clean

$(PY):
	$(PYTHON) -m venv $(VENV)
	$(PIP) install -q --upgrade pip

# Stamps so a second `make run` does not reinstall; they are redone when pyproject.toml changes.
$(VENV)/.stamp-install: pyproject.toml | $(PY)
	$(PIP) install -q -e .
	touch $@

$(VENV)/.stamp-test: pyproject.toml | $(PY)
	$(PIP) install -q -e ".[test]"
	touch $@ $(VENV)/.stamp-install

install: $(VENV)/.stamp-install
install-test: $(VENV)/.stamp-test

## make run: install and run the quick reproduction of the thesis results into $(OUT)/report.md and report.html
run: install
	$(VENV)/bin/jaxclutter reproduce --quick --out $(OUT)

## make browser: Debian's chromium for tests/test_report_browser.py (loads the report pages headless);
## installed with apt-get where it is missing (the machines run as root). Without apt-get it says so and
## that test is skipped with the same reason; an apt-get that fails stops make.
browser:
	@if command -v chromium >/dev/null 2>&1 || command -v chromium-browser >/dev/null 2>&1; then :; \
	elif command -v apt-get >/dev/null 2>&1; then \
	  echo "make: installing chromium with apt-get (for the report-page browser test) ..."; \
	  { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium; } >/dev/null 2>&1 || \
	  { echo "make: apt-get install -y chromium failed (root needed): install it and run make test again" >&2; exit 1; }; \
	  command -v chromium >/dev/null 2>&1 || { echo "make: apt installed no chromium command" >&2; exit 1; }; \
	else \
	  echo "make: chromium is missing and there is no apt-get: tests/test_report_browser.py will be skipped" >&2; \
	fi

## make test: install with the test extras (and chromium) and run the test suite
test: install-test browser
	$(PY) -m pytest -q tests

## make bench: side-by-side benchmarks (CPU here; see RESULTS.md for the GPU commands)
bench: install-test
	$(PY) experiments/bench_kinematics.py --out runs/bench/bench_kinematics.json

## make wheel-check: build the wheel, install it (not editable) into a fresh virtual environment and
## run `jaxclutter --help` and the quick collision-data chapter from a folder outside the source tree
## (pip reuses its cache of the dependencies; the folder is removed afterwards unless KEEP=1)
wheel-check: | $(PY)
	@set -e; d=$$(mktemp -d /tmp/jaxclutter-wheel-check.XXXXXX); src=$$(pwd); \
	trap 'test -n "$(KEEP)" || rm -rf "$$d"' EXIT; \
	rm -rf build; \
	$(PIP) wheel -q --no-deps -w "$$d/dist" . ; rm -rf build; \
	$(PY) -c "import sys, zipfile; n = set(zipfile.ZipFile(sys.argv[1]).namelist()); \
	need = {'jaxclutter/_data/robots/jaco2.json', 'jaxclutter/_data/robots/planar3.json', \
	'jaxclutter/_data/collision/d455_640x480.json', 'jaxclutter/cli.py'}; \
	assert need <= n, sorted(need - n); print('wheel holds', len(n), 'files incl. the data')" "$$d"/dist/jaxclutter-*.whl; \
	$(PYTHON) -m venv "$$d/venv"; \
	"$$d/venv/bin/python" -m pip install -q --no-compile "$$d"/dist/jaxclutter-*.whl; \
	cd "$$d"; \
	venv/bin/python -c "import jaxclutter, sys; from jaxclutter.utils.data import data_root; \
	assert sys.argv[1] not in jaxclutter.__file__, jaxclutter.__file__; \
	assert '_data' in str(data_root()), data_root(); print('installed at', jaxclutter.__file__, '; data', data_root())" "$$src"; \
	venv/bin/jaxclutter --help > /dev/null; \
	venv/bin/jaxclutter reproduce --quick --only collision_data --out run; \
	test -s run/report.md && test -s run/collision_data/metrics.json; \
	echo "wheel-check: ok"

clean:
	rm -rf $(VENV) runs
