# jaxclutter: one-command set-up. Needs only python3 (>= 3.11) with venv and pip, and PyPI.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
PIP := $(PY) -m pip
OUT ?= runs/reproduce

.PHONY: run test bench install install-test clean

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
	$(PY) experiments/bench_kinematics.py --out runs/bench

clean:
	rm -rf $(VENV) runs
