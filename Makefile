# Two commands for users: `make demo` and `make test`. Both create .venv when it is
# missing and install attjax with the extras they need; nothing else is assumed but
# Python >= 3.11 and make.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.attjax-installed

.PHONY: demo test bench lint clean

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test,bench,dev]'
	touch $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/attjax demo --out figures

test: $(STAMP)
	$(PY) -m pytest

bench: $(STAMP)
	$(PY) scripts/bench.py

lint: $(STAMP)
	$(VENV)/bin/ruff check attjax tests scripts notebooks
	$(VENV)/bin/ruff format --check attjax tests scripts

clean:
	rm -rf $(VENV) figures bench.json .pytest_cache
