# Two commands for users: `make demo` and `make test` (and `make docs`, the site). Both create .venv when it is
# missing and install attjax with the extras they need; nothing else is assumed but
# Python >= 3.11 and make.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.attjax-installed

.PHONY: demo test docs bench lint clean

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test,bench,dev,docs]'
	touch $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/attjax demo --out figures

test: $(STAMP)
	$(PY) -m pytest

# The site, in strict mode (any warning fails). Notebooks come executed from `make test`
# (build/notebooks); one with no fresh copy is executed here.
docs: $(STAMP)
	NO_MKDOCS_2_WARNING=1 $(VENV)/bin/mkdocs build --strict

bench: $(STAMP)
	$(PY) scripts/bench.py

lint: $(STAMP)
	$(VENV)/bin/ruff check attjax tests scripts notebooks docs
	$(VENV)/bin/ruff format --check attjax tests scripts docs

clean:
	rm -rf $(VENV) figures bench.json .pytest_cache build site
