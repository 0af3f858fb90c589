# piezo-fw: every target that needs Python depends on `setup`, so each one works alone
# on a fresh machine.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: setup run test bench clean firmware check-firmware library verify package fmu fuzz

setup: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

GEN     := firmware_c/generated
# Installs the named tools where they are missing (Debian packages, apt-get; root), or stops with
# one line naming the tool and the command that installs it. With no names: all make verify uses.
TOOLS   := bash firmware_c/tools/install-verify-tools.sh

# Design the default stage, regenerate its firmware (committed under firmware_c/generated/, so
# every change shows in review) and compile both flavours into build/libpzc.so.
# --allow-uncertified: neither law of the default spec holds a disk margin of 0.67 at every corner
# of its declared [uncertainty] yet (issue 25: the notch and the retune under the certificate are
# to come); the certificate in design.json and the generated header say so.
firmware: setup
	mkdir -p build
	$(PY) -m sim design default --allow-uncertified -o build/design.json
	$(PY) -m codegen build/design.json -o $(GEN)
	$(MAKE) library

# Design the default stage and fail if the committed firmware is not what it generates (writes
# nothing under firmware_c/): verify and bench check the committed files, never fresh copies.
check-firmware: setup
	mkdir -p build
	$(PY) -m sim design default --allow-uncertified -o build/design.json
	$(PY) -m codegen build/design.json --check $(GEN)

library: setup
	mkdir -p build
	$(PY) -m codegen.build -o build/libpzc.so -I $(GEN) $(GEN)/pzc_controller.c $(GEN)/pzc_controller_f64.c $(GEN)/pzc_controller_f32.c

# The main job on the built-in default stage: identify the PI model from the plant's record,
# design, generate, compile, then Table 2 and the figures with the firmware in the loop, and a
# 64-draw robustness campaign of the proposed law, the robust PID and the PID tuned on the
# nominal plant alone (pid-nominal: the same stage designed with pid_gain_set = "nominal").
run: setup
	mkdir -p build/run
	$(PY) -m sim record identification --out build/run/identification.csv
	$(PY) -m design identify build/run/identification.csv --skip 0 -o build/run/model.json
	$(PY) -m sim design default --allow-uncertified --model build/run/model.json -o build/run/design.json
	$(PY) -m codegen build/run/design.json -o build/run/firmware
	$(PY) -m codegen.build -o build/run/libpzc.so -I build/run/firmware \
		build/run/firmware/pzc_controller.c build/run/firmware/pzc_controller_f64.c build/run/firmware/pzc_controller_f32.c
	$(PY) -m sim design pid_nominal --allow-uncertified --model build/run/model.json -o build/run/design_pid_nominal.json
	$(PY) -m codegen build/run/design_pid_nominal.json -o build/run/firmware_pid_nominal
	$(PY) -m codegen.build -o build/run/libpzc_pid_nominal.so -I build/run/firmware_pid_nominal \
		build/run/firmware_pid_nominal/pzc_controller.c build/run/firmware_pid_nominal/pzc_controller_f64.c
	rm -rf build/report/robustness
	$(PY) -m sim campaign robustness --design build/run/design.json --library build/run/libpzc.so \
		--controllers smc-fixed,pid-fixed,pid-nominal=pid-fixed@build/run/design_pid_nominal.json,build/run/libpzc_pid_nominal.so \
		--draws 64 --duration 10 --out build/report/robustness
	$(PY) -m sim report --design build/run/design.json --library build/run/libpzc.so --out build/report \
		--campaign build/report/robustness

# worksteal: the bit-exact runs take a minute or two each; idle workers take queued tests from
# busy ones, so the two cores finish together. --durations=10: where the time goes, every run.
test: setup
	$(PY) -m pytest -q -n 2 --dist worksteal --durations=10

# Target verification: installs the cross toolchains and simulators it lacks (Debian packages),
# then checks the firmware bit-exact against the bit-true model on host builds (gcc, clang,
# -O0..-Os), PowerPC 603e, 32-bit ARM, Cortex-M4 and AVR, under ASan+UBSan, with Frama-C EVA,
# cppcheck's MISRA addon and libFuzzer -> build/verify/summary.json; then the same on the notch design
# (design/specs/notch.toml, the example block) -> build/verify-notch/summary.json. Fails on any shortfall.
verify: check-firmware library
	$(TOOLS)
	$(PY) -m sim.verification.verify --design build/design.json --firmware $(GEN) --out build/verify
	$(PY) -m sim design notch --allow-uncertified -o build/notch/design.json
	$(PY) -m codegen build/notch/design.json -o build/notch/generated
	$(PY) -m sim.verification.verify --design build/notch/design.json --firmware build/notch/generated \
	    --out build/verify-notch --fuzz-seconds 30 --no-fuzz-variants

# The integration package for DSP / dSPACE builds, with pzc_controller.a2l: the calibration blocks
# and the SMC state of a reference Cortex-M4 image, checked against the image's DWARF. Installs
# arm-none-eabi-gcc with newlib (the image's compiler) if it is missing.
package: setup
	$(TOOLS) arm-none-eabi-gcc
	rm -rf build/firmware
	mkdir -p build
	$(PY) -m sim design default --allow-uncertified -o build/design.json
	$(PY) -m codegen build/design.json --package build/firmware
	$(PY) -m sim.verification.a2l_image build/design.json --out build/firmware

# The FMI 2.0 co-simulation FMU (host gcc and FMPy's headers, from .venv: nothing to install).
fmu: setup
	mkdir -p build
	$(PY) -m sim design default --allow-uncertified -o build/design.json
	$(PY) -m codegen build/design.json --fmu build/pzc.fmu

# Benchmarks -> build/bench/*.json (docs/commands.md, The other make targets). Installs valgrind (callgrind's counts) and
# arm-none-eabi-gcc with newlib (the Cortex-M4 counts, in Unicorn) if they are missing.
bench: check-firmware library
	$(TOOLS) valgrind arm-none-eabi-gcc
	$(PY) -m sim.verification.bench --out build/bench
	$(PY) -m sim.verification.m4_figures  # the package README's Cortex-M4 table (firmware_c/targets/cortex-m4/figures.json)
	$(PY) -m sim.experiments.campaign_bench --design build/design.json --library build/libpzc.so --out build/bench

clean:
	rm -rf build .pytest_cache
	find . -name __pycache__ -type d -prune -exec rm -rf {} +

# libFuzzer alone for FUZZ_S seconds on the default design's committed firmware (checked first, as
# for verify) -> build/fuzz/summary.json; prints executions and execs/s, fails on a finding.
# Installs clang with libFuzzer's runtime (libclang-rt-14-dev) if they are missing.
FUZZ_S ?= 60
fuzz: check-firmware
	$(TOOLS) clang
	$(PY) -m sim.verification.fuzz --seconds $(FUZZ_S) --firmware $(GEN) --out build/fuzz
