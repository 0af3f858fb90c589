# piezo-fw: every target that needs Python depends on `setup`, so each one works alone
# on a fresh machine.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: setup run test bench clean firmware

setup: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

CC      := gcc
CSTRICT := -std=c99 -pedantic -Wall -Wextra -Wconversion -Wsign-conversion -Werror
GEN     := firmware_c/generated

# Design the default stage, generate its firmware (committed under firmware_c/generated/, so
# every change shows in review) and compile both flavours into build/libpzc.so.
firmware: setup
	mkdir -p build
	$(PY) -m design default -o build/design.json
	$(PY) -m codegen build/design.json -o $(GEN)
	$(CC) $(CSTRICT) -O2 -fPIC -shared -Ifirmware_c -I$(GEN) -o build/libpzc.so $(GEN)/pzc_controller.c $(GEN)/pzc_controller_f64.c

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
