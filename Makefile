# piezo-fw: every target that needs Python depends on `setup`, so each one works alone
# on a fresh machine.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: setup run test bench clean

setup: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

# The main job on the built-in default stage.
run: setup
	$(PY) -m sim openloop sim/scenarios/table2.toml --out build/openloop/table2
	$(PY) -m sim record sim/scenarios/identification.toml --out build/identification.csv

test: setup
	$(PY) -m pytest -q

bench: setup
	$(PY) -m sim.bench --out build/bench

clean:
	rm -rf build .pytest_cache
	find . -name __pycache__ -type d -prune -exec rm -rf {} +
