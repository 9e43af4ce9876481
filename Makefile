# softlanding: `make demo`, `make test`, `make bench`, `make docs`, `make lint`. Each target creates .venv when missing.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed-stamp
# optional extras the test suite exercises: dask (LocalCluster tests), CasADi (collocation check),
# optuna (the off-the-shelf run-to-run baseline), h5py (HDF5 records), filterpy (the estimator cross-check),
# Sphinx and its extensions (make docs), ruff, mypy and build (make lint, the packaging check)
EXTRAS := test,distributed,casadi,r2r,hdf5,bench,docs,lint

.PHONY: all demo test bench docs lint reproduce reproduce-quick clean distclean

all: test

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --disable-pip-version-check -e '.[$(EXTRAS)]'
	touch $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/softlanding demo

# the suite on every core (pytest-xdist): a test file stays on one worker, so that its module-level
# fixtures (the smoke reproduction, the tutorial run) are computed once; JOBS=0 runs it in-process
JOBS ?= auto
test: $(STAMP)
	$(PY) -m pytest -q -n $(JOBS) --dist loadfile

# the documentation site: the user guide, the executed example gallery and the API reference, warnings
# as errors and every reference inside the project resolved (nitpicky); open docs/_build/html/index.html
docs: $(STAMP)
	$(VENV)/bin/sphinx-build -b html -W --keep-going -n -q docs docs/_build/html

# lint (ruff), format check (ruff format) and the type check of the public API (mypy)
lint: $(STAMP)
	$(VENV)/bin/ruff check src tests benchmarks examples docs
	$(VENV)/bin/ruff format --check src tests benchmarks examples docs
	$(VENV)/bin/mypy

bench: $(STAMP)
	set -e; for f in benchmarks/bench_*.py; do echo "== $$f"; $(PY) $$f; done

reproduce: $(STAMP)
	$(VENV)/bin/softlanding reproduce --out out/reproduce

reproduce-quick: $(STAMP)
	$(VENV)/bin/softlanding reproduce --quick --out out/reproduce-quick

clean:
	rm -rf out .pytest_cache .hypothesis docs/_build docs/api docs/gallery docs/sg_execution_times.rst
	find src -name '*.nbi' -o -name '*.nbc' | xargs rm -f

distclean: clean
	rm -rf $(VENV)
