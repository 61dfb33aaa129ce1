PY ?= .venv/bin/python
JOBS ?= 2

.PHONY: install test lint bench samples

install:
	python3 -m venv .venv
	.venv/bin/pip install -q --upgrade pip
	.venv/bin/pip install -q -e '.[dev,bench]'

test:
	$(PY) -m pytest -n $(JOBS) tests

lint:
	$(PY) -m ruff check flatten_cli tests scripts
	$(PY) -m mypy flatten_cli

bench:
	$(PY) scripts/bench.py

samples:
	$(PY) scripts/make_samples.py
