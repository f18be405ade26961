# jaxclutter: one-command set-up. Needs only python3 (>= 3.11) with venv and pip, and PyPI.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
PIP := $(PY) -m pip
OUT ?= runs/reproduce

.PHONY: run test bench install install-test wheel-check clean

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

## make run: install and run the quick reproduction of the thesis results into $(OUT)/report.md
run: install
	$(VENV)/bin/jaxclutter reproduce --quick --out $(OUT)

## make test: install with the test extras and run the test suite
test: install-test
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
