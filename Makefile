# Two commands do everything from a fresh clone: `make demo` and `make test`.
# The virtual environment lives at .venv/ and is (re)built only when pyproject.toml changes.
VENV    := .venv
PY      := $(VENV)/bin/python
STAMP   := $(VENV)/.installed
PYTHON  ?= python3

.PHONY: demo test test-slow bench lint setup clean-venv

setup: $(STAMP)

$(STAMP): pyproject.toml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	@$(PY) -m pip install -q --disable-pip-version-check --upgrade pip
	@# torch first and exactly: the CPU build lies on this disk; a range would pull CUDA.
	@$(PY) -m pip install -q --disable-pip-version-check torch==2.13.0
	@$(PY) -m pip install -q --disable-pip-version-check -e '.[dev]'
	@touch $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/flightcombat demo

test: $(STAMP)
	$(PY) -m pytest -q

test-slow: $(STAMP)
	$(PY) -m pytest -q -m slow

bench: $(STAMP)
	$(PY) benchmarks/env_speed.py
	$(PY) benchmarks/td3_speed.py

lint: $(STAMP)
	$(VENV)/bin/ruff check flightcombat tests benchmarks

clean-venv:
	rm -rf $(VENV)
