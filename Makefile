# softlanding: `make demo`, `make test`, `make bench`. Each target creates .venv when missing.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed-stamp

.PHONY: all demo test bench clean distclean

all: test

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --disable-pip-version-check -e '.[test,distributed]'
	touch $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/softlanding demo

test: $(STAMP)
	$(PY) -m pytest -q

bench: $(STAMP)
	$(PY) benchmarks/bench_simulate.py

clean:
	rm -rf out .pytest_cache .hypothesis
	find src -name '*.nbi' -o -name '*.nbc' | xargs rm -f

distclean: clean
	rm -rf $(VENV)
