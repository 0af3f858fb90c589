"""FMU and integration package (issue 7).

- FMPy's validate_fmu finds nothing; FMPy's own master (simulate_fmu) runs the FMU; the source
  FMU rebuilds from its sources (and the FMI headers), with the strict flags and with FMPy's
  CMake build of source FMUs; the same design renders the same FMU text, GUID included.
- Closed loop through FMPy's FMU2Slave against the Python plant on 3 s of table2: the same DAC
  codes (and u, S, P_est, volts) as the shared library, bit for bit, SMC and PID, feeding the ADC
  codes (use_codes) and feeding the analog SI values (the FMU's ADCs quantise like the plant's).
- Wrong inputs (NaN, +-inf, huge, out-of-range codes) saturate as documented; wrong calls (step
  size, law, state, value references, foreign state bytes) are refused with fmi2Error; the host
  survives, also under UBSan.
- The float32 flavour (parameter flavour = 1) gives the DAC codes, u, S and P_est of the numpy
  float32 model (BitTrueSmc32, BitTruePid32) bit for bit on a recorded stream, and not the fixed
  flavour's; a calibration parameter (cal.smc.*) set between two steps changes the following
  codes exactly as the bit-true model of the tuned design predicts, survives a saved state moved
  to another instance, and fmi2Reset restores the design's block; a wrong flavour is refused.
- `make package`'s folder builds with cmake from an empty folder, as a subdirectory with -Werror
  and through the Makefile fragment; its Simulink wrapper converts SI inputs like the FMU.
"""
from __future__ import annotations

import dataclasses
import math
import os
import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Slave,
    calloc,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    free,
)
from fmpy.validation import validate_fmu

from codegen.fmu import (
    FMI_HEADERS,
    MODEL_IDENTIFIER,
    SOURCE_FILES,
    build_fmu,
    calibration,
    converters,
    fmi_headers_dir,
    render_fmu,
)
from codegen.generate import generate, parameters
from codegen.package import README_FILES, render_package, write_package
from design.spec import load_spec
from design.typed import Design, FrozenDict
from sim.loop.closed_loop import run_closed_loop
from sim.loop.firmware import Firmware, FirmwareController, to_q
from sim.loop.plant_design import design_from_spec
from sim.plant.model import Plant
from sim.plant.scenario import load_scenario
from sim.plant.signals import reference, sample_times
from sim.verification.bittrue import BitTrueController, BitTrueSmc
from sim.verification.bittrue_f32 import BitTruePid32, BitTrueSmc32
from tests.conftest import ROOT, STRICT, compile_library, missing_tool

UBSAN = ["-fsanitize=undefined", "-fsanitize=float-cast-overflow", "-fno-sanitize-recover=all"]
NAN, INF = float("nan"), float("inf")


@pytest.fixture(scope="module")
def built(tmp_path_factory, plant_model):
    """One design (no range simulation: quick), its shared library, its FMU, extracted."""
    spec = load_spec("default").replace(fixed_point={"simulation_s": 0.0})
    design = design_from_spec(spec, plant_model)
    out = tmp_path_factory.mktemp("fmu")
    generate(design, out / "fw")
    library = compile_library([out / "fw" / "pzc_controller.c", out / "fw" / "pzc_controller_f64.c"], out / "libpzc.so")
    fmu = build_fmu(design, out / "pzc.fmu")
    unzip = Path(extract(str(fmu), str(out / "unzipped")))
    md = read_model_description(str(fmu))
    return SimpleNamespace(design=design, fw=Firmware(library), fmu=fmu, unzip=unzip, md=md, out=out,
                           vr={v.name: v.valueReference for v in md.modelVariables})


class Log:
    """FMI logger callbacks that keep (status, category, message).

    No fmpy.logging.addLoggerProxy: it keeps the last logger it wrapped in a process-wide
    variable, which FMPy's default callbacks then call after this object is gone. The FMU's
    messages carry no arguments (it formats them itself and writes '%' as '%%').
    """

    def __init__(self):
        self.messages = []

        def logger(env, name, status, category, message):
            self.messages.append((status, category.decode(), message.decode().replace("%%", "%")))

        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = self._logger = fmi2CallbackLoggerTYPE(logger)
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)

    def texts(self, status=None):
        return [m for s, _, m in self.messages if status is None or s == status]


def open_slave(unzip, md, law=0, use_codes=False, log=None, library=None, instance="pzc", flavour=0):
    slave = FMU2Slave(guid=md.guid, unzipDirectory=str(unzip), modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName=instance, libraryPath=None if library is None else str(library))
    slave.instantiate(callbacks=None if log is None else log.callbacks)
    init_slave(slave, md, law, use_codes, flavour)
    return slave


def init_slave(slave, md, law, use_codes, flavour=0):
    vr = {v.name: v.valueReference for v in md.modelVariables}
    slave.setupExperiment(startTime=0.0)
    slave.setInteger([vr["law"]], [law])
    slave.setBoolean([vr["use_codes"]], [use_codes])
    slave.setInteger([vr["flavour"]], [flavour])
    slave.enterInitializationMode()
    slave.exitInitializationMode()


class FmuController:
    """The FMU through FMPy's FMU2Slave, as a closed-loop controller (sim.closed_loop's interface):
    set the sample's inputs, doStep(t_k, Ts), and the outputs are the code to hold over the step."""

    def __init__(self, built, law, use_codes=True, log=None):
        self.slave = open_slave(built.unzip, built.md, law=("smc", "pid").index(law), use_codes=use_codes, log=log)
        self.md, self.law, self.use_codes = built.md, ("smc", "pid").index(law), use_codes
        self.ts = built.design.sample_time_s
        vr = built.vr
        self.codes_in = [vr["pos_code"], vr["force_code"]]
        self.si_in = [vr["position_m"], vr["force_N"], vr["xd_m"], vr["vd_m_per_s"], vr["ad_m_per_s2"]]
        self.refs_in = self.si_in[2:]
        self.int_out = [vr["dac_code"], vr["adc_pos_code"], vr["adc_force_code"]]
        self.real_out = [vr["u_N"], vr["S"], vr["p_est_N"], vr["voltage_V"]]
        self.k = 0
        self.u = self.s = self.p_est = self.volts = 0.0
        self.adc = (0, 0)

    def reset(self):
        self.slave.reset()
        init_slave(self.slave, self.md, self.law, self.use_codes)
        self.k = 0

    def _finish(self):
        self.slave.doStep(self.k * self.ts, self.ts)
        self.k += 1
        code, pos, force = self.slave.getInteger(self.int_out)
        self.u, self.s, self.p_est, self.volts = self.slave.getReal(self.real_out)
        self.adc = (pos, force)
        return code

    def step(self, pos_code, force_code, xd, vd, ad):
        self.slave.setInteger(self.codes_in, [pos_code, force_code])
        self.slave.setReal(self.refs_in, [xd, vd, ad])
        return self._finish()

    def step_si(self, position_m, force_N, xd, vd, ad):
        self.slave.setReal(self.si_in, [position_m, force_N, xd, vd, ad])
        return self._finish()

    def close(self):
        self.slave.terminate()
        self.slave.freeInstance()


def table2_3s(design):
    return load_scenario("table2").replace(run={"duration_s": 3.0, "sample_time_s": design.sample_time_s})


# ------------------------------------------------------------------------------ the FMU itself
def test_fmpy_validation_is_clean_and_the_fmu_is_a_source_fmu(built):
    assert validate_fmu(str(built.fmu)) == []
    with zipfile.ZipFile(built.fmu) as zf:
        names = set(zf.namelist())
    assert f"binaries/linux64/{MODEL_IDENTIFIER}.so" in names
    for name in (*SOURCE_FILES, "pzc_controller.h", "pzc_params.h", "pzc_controller_f32.h", "pzc_params_f32.h",
                 "pzc_fixed.h"):
        assert f"sources/{name}" in names, name
    for name in FMI_HEADERS:  # the importer's own (FMI 2.0); FMPy's are edited copies
        assert f"sources/{name}" not in names, name
    assert built.md.fmiVersion == "2.0" and built.md.coSimulation.modelIdentifier == MODEL_IDENTIFIER
    assert list(built.md.buildConfigurations[0].sourceFileSets[0].sourceFiles) == list(SOURCE_FILES)
    assert built.md.defaultExperiment.stepSize == repr(built.design.sample_time_s)
    assert render_fmu(Design.from_dict(built.design.to_dict())) == render_fmu(built.design)
    # The FMI headers come from FMPy at build time; none is kept in the repository.
    for folder in ("codegen", "firmware_c", "sim", "design", "tests", "docs"):
        assert not list((ROOT / folder).rglob("fmi2*.h")), folder


def test_fmpy_master_runs_it(built):
    """FMPy's own co-simulation master: default step size (Ts), every output recorded."""
    result = simulate_fmu(str(built.fmu), stop_time=0.02, start_values={"xd_m": 5e-6},
                          output=["dac_code", "voltage_V", "u_N", "S", "p_est_N", "adc_pos_code"])
    assert len(result) == 201
    assert np.all(np.isfinite(result["voltage_V"])) and np.all(np.isfinite(result["u_N"]))
    code_min, code_max = (getattr(built.design.fixed_point.constants, k) for k in ("code_min", "code_max"))
    assert np.all((result["dac_code"] >= code_min) & (result["dac_code"] <= code_max))
    with pytest.raises(FMICallException):  # another step size is refused
        simulate_fmu(str(built.fmu), stop_time=0.01, output_interval=2 * built.design.sample_time_s)


def test_sources_rebuild_the_binary(built, tmp_path):
    """The sources inside compile with nothing but the FMI headers (strict flags, -Werror), and with
    FMPy's CMake build of source FMUs; each rebuilt binary steps exactly as the shipped one."""
    sources = built.unzip / "sources"
    strict = tmp_path / "strict.so"
    done = subprocess.run(["gcc", *STRICT, "-O2", "-fPIC", "-shared", f"-I{sources}", f"-I{fmi_headers_dir()}",
                           "-o", str(strict),
                           *(str(sources / f) for f in SOURCE_FILES)], capture_output=True, text=True)
    assert done.returncode == 0 and not done.stderr, done.stderr
    binaries = [strict]
    cmake = shutil.which("cmake")
    if cmake:
        from fmpy.build import build_platform_binary

        source_only = tmp_path / "source_only"
        shutil.copytree(built.unzip, source_only)
        shutil.rmtree(source_only / "binaries")
        (tmp_path / "cmake_build").mkdir()
        build_platform_binary(source_only, build_dir=tmp_path / "cmake_build")
        binaries.append(source_only / "binaries" / "linux64" / f"{MODEL_IDENTIFIER}.so")
    rng = np.random.default_rng(7)
    records = [(int(p), int(f), float(x)) for p, f, x in
               zip(rng.integers(10000, 40000, 300), rng.integers(13000, 14000, 300), rng.uniform(0, 2e-5, 300))]

    def codes(library):
        slave = open_slave(built.unzip, built.md, use_codes=True, library=library, instance=str(library))
        out = []
        for k, (p, f, x) in enumerate(records):
            slave.setInteger([built.vr["pos_code"], built.vr["force_code"]], [p, f])
            slave.setReal([built.vr["xd_m"]], [x])
            slave.doStep(k * built.design.sample_time_s, built.design.sample_time_s)
            out.append(slave.getInteger([built.vr["dac_code"]])[0])
        slave.terminate()
        slave.freeInstance()
        return out

    shipped = codes(None)
    for library in binaries:
        assert codes(library) == shipped, library
    if cmake is None:  # the strict build was checked; say loudly that FMPy's CMake build was not
        missing_tool("cmake", "FMPy's CMake build of the source FMU")


# ------------------------------------------------------------------------------ bit for bit in closed loop
@pytest.mark.parametrize("law", ["smc", "pid"])
def test_closed_loop_codes_are_the_librarys_bit_for_bit(built, law):
    scenario = table2_3s(built.design)
    ref = run_closed_loop(scenario, FirmwareController(built.design, law, "fixed", built.fw), progress=False)
    fmu = FmuController(built, law, use_codes=True)
    run = run_closed_loop(scenario, fmu, progress=False)
    fmu.close()
    assert len(run["dac_code"]) == 30000
    mismatch = np.flatnonzero(run["dac_code"] != ref["dac_code"])
    assert mismatch.size == 0, f"first DAC code mismatch at sample {mismatch[:1]}"
    for name in ("u", "s", "p_est", "volts", "position", "pos_code", "force_code"):
        assert np.array_equal(run[name], ref[name]), name
    assert len(set(ref["dac_code"].tolist())) > 1000  # the run exercises the compensator


def test_closed_loop_with_si_inputs_quantises_like_the_plant(built):
    """position_m and force_N are the analog values the plant's ADCs see (state + sensor noise, as
    Plant.measure computes them): the FMU's ADCs give the plant's codes, and the loop the library's."""
    scenario = table2_3s(built.design)
    ref = run_closed_loop(scenario, FirmwareController(built.design, "smc", "fixed", built.fw), progress=False)
    fmu = FmuController(built, "smc", use_codes=False)
    plant = Plant(scenario)
    t = sample_times(scenario)
    xd, vd, ad = reference(scenario, t)
    codes, adc, volts = [], [], []
    for k in range(len(t)):
        i = min(plant.k, len(plant._position_noise) - 1)  # Plant.measure's analog values
        analog = (float(plant.state[0]) + plant._position_noise[i], plant.contact_force + plant._force_noise[i])
        measured = plant.measure()
        codes.append(fmu.step_si(*analog, xd[k], vd[k], ad[k]))
        adc.append(fmu.adc == measured)
        volts.append(fmu.volts == plant.apply(codes[-1]))
    fmu.close()
    assert all(adc), f"FMU ADC differs from the plant's at sample {adc.index(False)}"
    assert np.array_equal(np.array(codes), ref["dac_code"])
    assert all(volts)


# ------------------------------------------------------------------------------ wrong inputs, wrong calls
def adc_rule(value, conv):
    """The documented ADC: floor((v - min)/lsb + 1/2) saturated; NaN -> 0 (Converter.code_of otherwise)."""
    if math.isnan(value):
        return 0
    t = (value - conv.low) / conv.lsb + 0.5
    if math.isinf(t):
        return conv.max_code if t > 0 else 0
    return conv.code_of(value)


def q_rule(value, frac, fp):
    """The documented reference conversion: sim.loop.firmware.to_q; NaN -> 0, +-inf saturate."""
    if math.isnan(value):
        return 0
    if math.isinf(value * 2.0**frac + 0.5):  # also a huge finite value: to_q cannot floor inf
        return fp.word_max if value > 0 else fp.word_min
    return to_q(value, frac, fp.word_min, fp.word_max)


def hostile_records(design, n=3000, seed=3):
    """SI inputs mixing ordinary values with NaN, +-inf, huge, tiny, out-of-range and exact ties."""
    rng = np.random.default_rng(seed)
    cv = converters(design)
    pos, force = cv["position_adc"], cv["force_adc"]
    specials = [NAN, INF, -INF, 1e300, -1e300, 5e-324, -0.0, 1.0, -1.0]
    records = []
    for k in range(n):
        row = [rng.uniform(pos.low, pos.high), rng.uniform(force.low, 0.5), rng.uniform(0, 2e-5),
               rng.uniform(-1e-3, 1e-3), rng.uniform(-1, 1)]
        for j in range(5):
            r = rng.random()
            if r < 0.08:
                row[j] = specials[rng.integers(len(specials))]
            elif r < 0.12:
                row[j] *= 1e4  # out of the ADC range or the Q word
        if k % 97 == 0:  # exactly half an LSB: the tie rounds up
            c = int(rng.integers(0, pos.max_code))
            row[0] = pos.low + (c + 0.5) * pos.lsb
        records.append([float(v) for v in row])
    return records


def test_wrong_inputs_saturate_as_documented(built):
    """Every hostile record: the FMU's ADC codes follow the documented rule, and its DAC code is the
    library's for the documented codes and references; outputs stay finite and inside their limits."""
    d = built.design
    fp, f = d.fixed_point, d.fixed_point.formats
    cv = converters(d)
    log = Log()
    fmu = FmuController(built, "smc", use_codes=False, log=log)
    lib = FirmwareController(d, "smc", "fixed", built.fw)
    consts = fp.constants
    for k, (p, fo, xd, vd, ad) in enumerate(hostile_records(d)):
        code = fmu.step_si(p, fo, xd, vd, ad)
        want_adc = (adc_rule(p, cv["position_adc"]), adc_rule(fo, cv["force_adc"]))
        assert fmu.adc == want_adc, (k, p, fo)
        want = lib._step(lib._ptr, *want_adc, q_rule(xd, f["position"], fp), q_rule(vd, f["velocity"], fp),
                         q_rule(ad, f["acceleration"], fp))
        assert code == want, (k, p, fo, xd, vd, ad)
        assert consts.code_min <= code <= consts.code_max
        assert all(math.isfinite(v) for v in (fmu.u, fmu.s, fmu.p_est, fmu.volts))
        assert d.converters.voltage_min_V <= fmu.volts <= d.converters.voltage_max_V
    warnings = log.texts(status=1)
    for name in ("position_m", "force_N", "xd_m", "vd_m_per_s", "ad_m_per_s2"):
        nan = [m for m in warnings if m.startswith(f"input {name} is NaN")]
        sat = [m for m in warnings if m.startswith(f"input {name} =") and "saturated" in m]
        assert len(nan) == 1 and len(sat) == 1, (name, nan, sat)  # each reported once
    fmu.close()


def test_out_of_range_codes_saturate(built):
    lib = FirmwareController(built.design, "smc", "fixed", built.fw)
    fmu = FmuController(built, "smc", use_codes=True)
    top = converters(built.design)["position_adc"].max_code
    for pos, force in [(-1, 70000), (2**31 - 1, -(2**31)), (top + 1, top), (0, -5), (30000, 13107)]:
        code = fmu.step(pos, force, 5e-6, 0.0, 0.0)
        want = (min(max(pos, 0), top), min(max(force, 0), top))
        assert fmu.adc == want
        assert code == lib.step(*want, 5e-6, 0.0, 0.0)
    fmu.close()


def abuse(unzip, md, library=None):
    """A careless host: every call below must return (errors are FMICallException), never crash."""
    vr = {v.name: v.valueReference for v in md.modelVariables}
    ts = float(md.defaultExperiment.stepSize)
    log = Log()
    slave = FMU2Slave(guid=md.guid, unzipDirectory=str(unzip), modelIdentifier=md.coSimulation.modelIdentifier,
                      libraryPath=None if library is None else str(library))
    slave.instantiate(callbacks=log.callbacks)
    refused = []

    def expect_error(call, *args):
        try:
            call(*args)
        except FMICallException as err:
            refused.append(err.status)
            return
        raise AssertionError(f"{call.__name__}{args} was accepted")

    expect_error(slave.doStep, 0.0, ts)                   # before initialisation
    expect_error(slave.setInteger, [vr["law"]], [2])      # law must be 0 or 1
    expect_error(slave.setInteger, [vr["flavour"]], [2])  # flavour must be 0 or 1
    expect_error(slave.setInteger, [vr["flavour"]], [-1])
    expect_error(slave.setReal, [vr["voltage_V"]], [1.0])  # outputs are not settable
    expect_error(slave.getReal, [9999])                   # unknown value reference
    init_slave(slave, md, 0, False)
    expect_error(slave.setInteger, [vr["law"]], [1])      # fixed parameter after initialisation
    expect_error(slave.setBoolean, [vr["use_codes"]], [True])
    expect_error(slave.setInteger, [vr["flavour"]], [1])  # fixed parameter after initialisation
    state = slave.getFMUstate()
    inputs = [vr[n] for n in ("position_m", "force_N", "xd_m", "vd_m_per_s", "ad_m_per_s2")]
    outputs = [vr[n] for n in ("voltage_V", "u_N", "S", "p_est_N")]

    def drive():
        """Abusive inputs, then ordinary ones: the outputs after each step, from t = 0."""
        seen = []
        for k, values in enumerate(([NAN] * 5, [INF] * 5, [-INF] * 5, [1e308, -1e308, 1e308, -1e308, 1e308],
                                    [0.0] * 5, [2e-6, 0.05, 3e-6, 1e-3, 0.5], [4e-6, 0.0, 3e-6, 0.0, 0.0])):
            slave.setReal(inputs, values)
            slave.doStep(k * ts, ts)
            reals = slave.getReal(outputs)
            assert all(math.isfinite(v) for v in reals)
            seen.append((*reals, *slave.getInteger([vr["dac_code"]])))
        return seen

    first = drive()
    t = len(first) * ts
    # rollback: the saved state reproduces the same outputs, bit for bit ...
    slave.setFMUstate(state)
    assert drive() == first
    # ... and so does its serialised copy, restored over a state that has moved on
    blob = slave.serializeFMUstate(state)
    again = slave.deSerializeFMUstate(blob)
    slave.setFMUstate(again)
    assert drive() == first
    slave.setFMUstate(again)
    foreign = bytes([blob[0] ^ 0xFF]) + bytes(blob[1:])   # another FMU's magic number
    for bad in (bytes(len(blob)), bytes(blob[:-1]), bytes(blob) + b"\0", foreign):
        expect_error(slave.deSerializeFMUstate, bad)
    slave.freeFMUstate(again)
    slave.freeFMUstate(state)
    slave.reset()                                         # the same abuse, float32 flavour
    init_slave(slave, md, 0, False, flavour=1)
    state = slave.getFMUstate()
    first = drive()
    slave.setFMUstate(state)
    assert drive() == first
    slave.freeFMUstate(state)
    for step in (2 * ts, 0.0, -ts, NAN, INF):             # wrong step sizes
        slave.reset()
        init_slave(slave, md, 0, False)
        expect_error(slave.doStep, t, step)
    slave.reset()                                         # an errored instance comes back with reset
    init_slave(slave, md, 1, True)
    slave.setInteger([vr["pos_code"], vr["force_code"]], [-7, 1 << 30])
    slave.doStep(0.0, ts)
    slave.terminate()
    expect_error(slave.doStep, ts, ts)                    # after terminate
    slave.freeInstance()
    assert refused and all(s == 3 for s in refused), refused
    assert any("communicationStepSize" in m and "refused" in m for m in log.texts(status=3)), log.messages
    assert any("flavour must be 0 (fixed point) or 1 (float32)" in m for m in log.texts(status=3)), log.messages


def test_wrong_calls_are_refused_and_the_host_survives(built):
    abuse(built.unzip, built.md)
    bad = FMU2Slave(guid="{00000000-0000-0000-0000-000000000000}", unzipDirectory=str(built.unzip),
                    modelIdentifier=MODEL_IDENTIFIER)
    with pytest.raises(Exception, match="instantiate"):
        bad.instantiate()  # wrong GUID: fmi2Instantiate returns NULL


def test_host_survives_under_ubsan(built, tmp_path):
    """The same abuse with the wrapper and firmware built with UBSan (float-cast-overflow
    included: a NaN or inf converted to an integer would abort), in a child process."""
    sources = built.unzip / "sources"
    library = tmp_path / "pzc_ubsan.so"
    subprocess.run(["gcc", "-std=c99", "-O1", "-fPIC", "-shared", *UBSAN, f"-I{sources}", f"-I{fmi_headers_dir()}",
                    "-o", str(library),
                    *(str(sources / f) for f in SOURCE_FILES)], check=True)
    code = (f"from tests.test_fmu import abuse; from fmpy import read_model_description; "
            f"abuse({str(built.unzip)!r}, read_model_description({str(built.fmu)!r}), {str(library)!r})")
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0 and "runtime error" not in done.stderr, done.stderr[-3000:]


# ------------------------------------------------------------------------------ float32 flavour, calibration
SMC_STATE = ("first", "x", "v", "d", "fe", "u_prev", "S", "u", "xp", "vp", "dp")  # BitTrueSmc.words() order


@pytest.fixture(scope="module")
def stream(built):
    """600 samples recorded in closed loop on table2 (the bit-true fixed SMC against the plant):
    ADC codes and SI references, fed open loop below so that every controller sees the same."""
    ts = built.design.sample_time_s
    scenario = load_scenario("table2").replace(run={"duration_s": 0.06, "sample_time_s": ts})
    run = run_closed_loop(scenario, BitTrueController(built.design, "smc"), progress=False)
    rows = list(zip(run["pos_code"].tolist(), run["force_code"].tolist(), run["xd"].tolist(), run["vd"].tolist(),
                    run["ad"].tolist()))
    assert len(rows) >= 600
    return [(int(p), int(f), float(x), float(v), float(a)) for p, f, x, v, a in rows[:600]]


def fmu_step(slave, vr, ts, k, row):
    """Feed one recorded sample (ADC codes, SI references), doStep; the outputs after it."""
    pos, force, xd, vd, ad = row
    slave.setInteger([vr["pos_code"], vr["force_code"]], [pos, force])
    slave.setReal([vr["xd_m"], vr["vd_m_per_s"], vr["ad_m_per_s2"]], [xd, vd, ad])
    slave.doStep(k * ts, ts)
    return (slave.getInteger([vr["dac_code"]])[0], *slave.getReal([vr["u_N"], vr["S"], vr["p_est_N"]]))


def test_modeldescription_carries_flavour_and_the_calibration_block(built):
    variables = {v.name: v for v in built.md.modelVariables}
    flavour = variables["flavour"]
    assert (flavour.type, flavour.causality, flavour.variability, flavour.start) == ("Integer", "parameter", "fixed", "0")
    cal = [v for v in built.md.modelVariables if v.name.startswith("cal.")]
    blocks = parameters(built.design)
    want = [("cal.smc.comp." + p.name, p.value) for p in blocks["compensator"]]
    want += [("cal.smc." + p.name, p.value) for p in blocks["smc"]]
    assert [(v.name, int(v.start)) for v in cal] == want  # every field of pzc_smc_params_t, in order
    assert all((v.type, v.causality, v.variability) == ("Integer", "parameter", "tunable") for v in cal)
    law_r0 = variables["cal.smc.law_r0"]
    assert "2^-22" in law_r0.description and "N/(m/s)" in law_r0.description
    assert len({v.valueReference for v in built.md.modelVariables}) == len(built.md.modelVariables)
    assert [c["name"] for c in calibration(built.design)] == [n for n, _ in want]


@pytest.mark.parametrize("law", ["smc", "pid"])
def test_float32_flavour_is_the_float32_models_bit_for_bit(built, stream, law):
    """flavour = 1: DAC codes, u, S and P_est are BitTrueSmc32's / BitTruePid32's (references as a
    plain float cast, as numpy.float32 rounds); the fixed flavour gives other outputs on the same stream
    (its u is a Q11.20 word: it differs from the float32 u almost everywhere; the DAC codes differ on
    a few samples only, 18 of the SMC's and 1 of the PID's 600 when written)."""
    ts = built.design.sample_time_s
    index = ("smc", "pid").index(law)
    f32 = open_slave(built.unzip, built.md, law=index, use_codes=True, flavour=1, instance="f32")
    fixed = open_slave(built.unzip, built.md, law=index, use_codes=True, flavour=0, instance="fixed")
    assert f32.getInteger([built.vr["flavour"]]) == [1]
    model = (BitTrueSmc32 if law == "smc" else BitTruePid32)(built.design)
    got, want, fixed_out = [], [], []
    for k, row in enumerate(stream):
        got.append(fmu_step(f32, built.vr, ts, k, row))
        fixed_out.append(fmu_step(fixed, built.vr, ts, k, row))
        code = model.step(*row)
        if law == "smc":
            want.append((code, float(model.u), float(model.S), float(model.d)))
        else:
            want.append((code, float(model.u), float(model.I), 0.0))
    for slave in (f32, fixed):
        slave.terminate()
        slave.freeInstance()
    mismatch = [k for k, (g, w) in enumerate(zip(got, want)) if g != w]
    assert not mismatch, f"first mismatch at sample {mismatch[0]}: FMU {got[mismatch[0]]}, model {want[mismatch[0]]}"
    codes = [g[0] for g in got]
    assert len(set(codes)) > 50  # the stream moves the DAC
    assert sum(g[1] != f[1] for g, f in zip(got, fixed_out)) > len(got) // 2  # the parameter selects another step


def f32_rule(value):
    """The documented float32 reference conversion: a plain float cast; NaN -> 0, beyond FLT_MAX -> +-FLT_MAX."""
    if math.isnan(value):
        return np.float32(0.0)
    top = float(np.finfo(np.float32).max)
    return np.float32(min(max(value, -top), top))


def test_float32_flavour_with_wrong_si_inputs_follows_the_documented_rules(built):
    """Hostile SI inputs, flavour = 1: the ADC codes are the fixed flavour's rule, the references go in
    as documented (f32_rule), and the DAC code is BitTrueSmc32's for those; each input is logged once."""
    d = built.design
    cv = converters(d)
    log = Log()
    slave = open_slave(built.unzip, built.md, law=0, use_codes=False, flavour=1, log=log, instance="hostile32")
    vr, ts = built.vr, d.sample_time_s
    si = [vr[n] for n in ("position_m", "force_N", "xd_m", "vd_m_per_s", "ad_m_per_s2")]
    model = BitTrueSmc32(d)
    consts = d.fixed_point.constants
    for k, (p, fo, xd, vd, ad) in enumerate(hostile_records(d, n=1500, seed=5)):
        slave.setReal(si, [p, fo, xd, vd, ad])
        slave.doStep(k * ts, ts)
        code, pos, force = slave.getInteger([vr["dac_code"], vr["adc_pos_code"], vr["adc_force_code"]])
        assert (pos, force) == (adc_rule(p, cv["position_adc"]), adc_rule(fo, cv["force_adc"])), k
        assert code == model.step(pos, force, f32_rule(xd), f32_rule(vd), f32_rule(ad)), (k, xd, vd, ad)
        assert consts.code_min <= code <= consts.code_max
    slave.terminate()
    slave.freeInstance()
    warnings = log.texts(status=1)
    for name in ("xd_m", "vd_m_per_s", "ad_m_per_s2"):
        assert len([m for m in warnings if m.startswith(f"input {name} is NaN")]) == 1, name
        assert len([m for m in warnings if m.startswith(f"input {name} =") and "saturated" in m]) == 1, name


def tuned_law_coefficient(design: Design, delta: int) -> Design:
    """The design with the law dot's first coefficient `delta` larger (a term replaced; nothing else)."""
    law = design.fixed_point.dots["law"]
    term = dataclasses.replace(law.terms[0], coef=law.terms[0].coef + delta)
    dots = FrozenDict({**design.fixed_point.dots, "law": dataclasses.replace(law, terms=(term, *law.terms[1:]))})
    return dataclasses.replace(design, fixed_point=dataclasses.replace(design.fixed_point, dots=dots))


def load_words(model, words):
    """Put BitTrueSmc.words() of one model into another (the model reads its coefficients at construction)."""
    for name, value in zip(SMC_STATE, words):
        setattr(model, name, value)
    model.z = list(words[len(SMC_STATE):])


def test_calibration_parameter_changes_the_codes_as_the_model_predicts(built, stream):
    """cal.smc.law_r0 + 2^24 set after K steps: the following codes are those of BitTrueSmc built on a
    design whose law coefficient 0 is 2^24 larger, continued from the first model's state words.
    The tuned copy is part of the FMU state (restored in another instance after this one is reset,
    it still steps tuned), and fmi2Reset restores the design's block."""
    d, vr, ts = built.design, built.vr, built.design.sample_time_s
    name, delta, K = "cal.smc.law_r0", 1 << 24, 200
    start = {p.name: p.value for p in parameters(d)["smc"]}["law_r0"]
    tuned = tuned_law_coefficient(d, delta)
    assert {p.name: p.value for p in parameters(tuned)["smc"]}["law_r0"] == start + delta  # the field is that R
    slave = open_slave(built.unzip, built.md, law=0, use_codes=True, instance="tuned")
    assert slave.getInteger([vr[name]]) == [start]
    before, after, untuned = BitTrueController(d), BitTrueController(tuned), BitTrueController(d)
    got, want, plain, blob = [], [], [], None
    for k, row in enumerate(stream):
        if k == K:
            slave.setInteger([vr[name]], [start + delta])  # tunable: during stepping
            assert slave.getInteger([vr[name]]) == [start + delta]
            load_words(after.model, before.model.words())
            state = slave.getFMUstate()
            blob = slave.serializeFMUstate(state)
            slave.freeFMUstate(state)
        got.append(fmu_step(slave, vr, ts, k, row)[0])
        want.append((before if k < K else after).step(*row))
        plain.append(untuned.step(*row))
    assert got == want
    assert got[:K] == plain[:K] and got[K:] != plain[K:]  # the change acts, from the step after it
    slave.reset()  # back to the design's block
    assert slave.getInteger([vr[name]]) == [start]
    init_slave(slave, built.md, 0, True)
    assert [fmu_step(slave, vr, ts, k, row)[0] for k, row in enumerate(stream[:K + 100])] == plain[:K + 100]
    other = open_slave(built.unzip, built.md, law=0, use_codes=True, instance="other")
    restored = other.deSerializeFMUstate(blob)
    other.setFMUstate(restored)
    other.freeFMUstate(restored)
    assert other.getInteger([vr[name]]) == [start + delta]
    assert [fmu_step(other, vr, ts, k, row)[0] for k, row in enumerate(stream) if k >= K] == want[K:]
    for s in (slave, other):
        s.terminate()
        s.freeInstance()


def test_a_calibration_set_in_initialization_acts_from_the_first_step(built, stream):
    d, vr, ts = built.design, built.vr, built.design.sample_time_s
    start = {p.name: p.value for p in parameters(d)["smc"]}["law_r0"]
    tuned = tuned_law_coefficient(d, 1 << 24)
    slave = FMU2Slave(guid=built.md.guid, unzipDirectory=str(built.unzip), modelIdentifier=MODEL_IDENTIFIER)
    slave.instantiate()
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.setInteger([vr["cal.smc.law_r0"]], [start + (1 << 24)])
    slave.setBoolean([vr["use_codes"]], [True])
    slave.exitInitializationMode()
    model = BitTrueController(tuned)
    assert [fmu_step(slave, vr, ts, k, row)[0] for k, row in enumerate(stream[:300])] == [model.step(*r) for r in stream[:300]]
    slave.terminate()
    slave.freeInstance()


def test_a_wrong_flavour_is_refused_and_logged(built):
    log = Log()
    slave = FMU2Slave(guid=built.md.guid, unzipDirectory=str(built.unzip), modelIdentifier=MODEL_IDENTIFIER)
    slave.instantiate(callbacks=log.callbacks)
    for value in (2, -1, 1 << 30):
        with pytest.raises(FMICallException):
            slave.setInteger([built.vr["flavour"]], [value])
    assert slave.getInteger([built.vr["flavour"]]) == [0]  # unchanged
    assert len([m for m in log.texts(status=3) if "flavour must be 0 (fixed point) or 1 (float32)" in m]) == 3
    slave.setInteger([built.vr["flavour"]], [1])
    assert slave.getInteger([built.vr["flavour"]]) == [1]
    slave.freeInstance()


# ------------------------------------------------------------------------------ the integration package
CONSUMER_MAIN = r"""
#include <stdio.h>
#include <stdlib.h>
#include "pzc_simulink.h"

/* One line per sample: position_m force_N xd_m vd_m_per_s ad_m_per_s2; prints the DAC codes. */
int main(void)
{
    char line[512];
    pzc_sl_smc_t inst;
    pzc_sl_smc_init(&inst);
    while (fgets(line, sizeof line, stdin) != NULL) {
        char *p = line;
        double v[5];
        int i;
        for (i = 0; i < 5; ++i) { v[i] = strtod(p, &p); }
        printf("%u\n", (unsigned)pzc_sl_smc_step(&inst, v[0], v[1], v[2], v[3], v[4], NULL, NULL, NULL));
    }
    return 0;
}
"""


@pytest.fixture(scope="module")
def package(built, tmp_path_factory):
    folder = tmp_path_factory.mktemp("package") / "firmware"
    write_package(built.design, folder)
    return folder


def test_package_contents(built, package):
    names = {p.name for p in package.iterdir()}
    for name in ("README.md", "CMakeLists.txt", "pzc_firmware.mk", "pzc_fixed.h", "pzc_controller.c",
                 "pzc_controller.h", "pzc_params.h", "pzc_controller_f64.c", "pzc_simulink.c", "pzc_simulink.h",
                 "pzc_isr_example.c", "pzc_isr_example.h", "pzc_board.h", "pzc_simulink_stages.c",
                 "pzc_simulink_stages.h", "pzc_fixed_armv7em.h", "fixed-point.md"):
        assert name in names, name
    # the package stands alone: the specification its sources cite is in it
    assert (package / "fixed-point.md").read_text() == (ROOT / "docs/fixed-point.md").read_text()
    assert "fixed-point.md" in (package / "pzc_controller.c").read_text()
    readme = (package / "README.md").read_text()
    f = built.design.fixed_point.formats["position"]  # 32-bit words: Q(31-f).f
    for needle in ("Ts = 100 us", "C Caller", "S-Function Builder", "dSPACE", f"Q{31 - f}.{f}",
                   f"floor(xd * 2^{f} + 1/2)", "0.7629 nm"):
        assert needle in readme, needle
    for name in README_FILES:  # the README shows the very files
        assert (package / name).read_text() in readme
    assert render_package(built.design) == render_package(built.design)
    for name in ("pzc_isr_example.c", "pzc_simulink_stages.c"):
        done = subprocess.run(["gcc", *STRICT, "-c", f"-I{package}", "-DPZC_ISR_TIMER_CLOCK_HZ=25000000",
                               "-o", str(package.parent / "obj.o"), str(package / name)], capture_output=True, text=True)
        assert done.returncode == 0 and not done.stderr, done.stderr


SNIPPET_MAIN = r"""
#include <stdio.h>
#include "pzc_controller.h"

int main(void)
{
    pzc_smc_state_t st;
    long k;
    pzc_smc_init(&st);
    for (k = 0; k < 400; ++k) {
        const uint16_t pos = (uint16_t)(20000 + (k * 37) % 9000);
        const uint16_t force = (uint16_t)(13107 + (k % 5));
        const int32_t xd = (int32_t)(8796093 + 7036 * (k % 250));
        printf("%u\n", (unsigned)pzc_smc_step(&st, pos, force, xd, 0, 0));
    }
    return 0;
}
"""


def readme_make_snippet(readme: str) -> str:
    """The package README's make block, as written (its 4-space markdown indent removed)."""
    block = re.search(r"\nmake:\n\n((?:    .*\n)+)", readme)[1]
    return "".join(line[4:] + "\n" for line in block.splitlines())


def test_the_readmes_make_snippet_builds_as_written(built, package, tmp_path):
    """The README's make lines, word for word, with the user's strict CFLAGS (their own C
    standard: gnu11) and an LDFLAGS: they build and link, the package's objects get C99, and
    the program's DAC codes are the bit-true model's."""
    snippet = readme_make_snippet((package / "README.md").read_text())
    assert "main.o: CPPFLAGS += $(PZC_CPPFLAGS)" in snippet and "$(LDFLAGS)" in snippet
    user = tmp_path / "user"
    user.mkdir()
    (user / "main.c").write_text(SNIPPET_MAIN)
    (user / "Makefile").write_text(snippet.replace("path/to/firmware", package.as_posix()))
    cflags = " ".join(f for f in STRICT if not f.startswith("-std=")) + " -std=gnu11"
    done = subprocess.run(["make", "-C", str(user), "app", f"CFLAGS={cflags}", "LDFLAGS=-Wl,--as-needed"],
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    assert "-std=gnu11" in done.stdout and "-std=c99" in done.stdout  # the user's files keep theirs
    link = next(line for line in done.stdout.splitlines() if " -o app " in line)
    assert "--as-needed" in link and "-std=gnu11" in link  # the link line keeps CFLAGS and LDFLAGS
    codes = [int(c) for c in subprocess.run([str(user / "app")], capture_output=True, text=True, check=True).stdout.split()]
    model = BitTrueSmc(built.design.fixed_point)
    want = [model.step(20000 + (k * 37) % 9000, 13107 + k % 5, 8796093 + 7036 * (k % 250), 0, 0) for k in range(400)]
    assert codes == want


def readme_cmake_commands(readme: str) -> list[str]:
    """The package README's CMake command lines, as written: every line of an indented block that
    starts with `cmake `, a continuation (a trailing backslash) joined to it."""
    commands, line_open = [], False
    for line in readme.splitlines():
        text = line[4:] if line.startswith("    ") else None
        if line_open and text is not None:
            commands[-1] += "\n" + text
        elif text is not None and text.startswith("cmake "):
            commands.append(text)
        else:
            line_open = False
            continue
        line_open = text.rstrip().endswith("\\")
    return commands


def _run_as_printed(command: str, where: Path) -> subprocess.CompletedProcess:
    """A README command run by bash in `where`, as a user types it there (PWD is that folder)."""
    env = {k: v for k, v in os.environ.items() if k != "PWD"}
    return subprocess.run(["bash", "-c", command], cwd=where, env=env, capture_output=True, text=True)


def test_the_readmes_cmake_commands_build_install_and_cross_compile_as_written(built, package, tmp_path):
    """The README's CMake lines, word for word, from the folder that holds `firmware/`: the host
    build, the install with its find_package route (a program linked to pzc::firmware whose DAC
    codes are the bit-true model's), and the bare Cortex-M4 build with the shipped toolchain file
    (which failed as printed before: CMake never resolves a relative toolchain path against the
    folder it is run from)."""
    readme = (package / "README.md").read_text()
    commands = readme_cmake_commands(readme)
    host = next(c for c in commands if c.startswith("cmake -S firmware -B build "))
    m4 = [c for c in commands if "build-m4" in c]
    install = re.search(r"`(cmake --install build --prefix P)`", readme)[1]
    assert len(m4) == 2 and "CMAKE_TOOLCHAIN_FILE" in m4[0], commands
    shutil.copytree(package, tmp_path / "firmware")
    for command in (host, install.replace(" P", f" {tmp_path / 'prefix'}")):
        done = _run_as_printed(command, tmp_path)
        assert done.returncode == 0, (command, done.stdout[-2000:], done.stderr[-2000:])
    assert (tmp_path / "build" / "libpzc_firmware.a").is_file()

    user = tmp_path / "user"
    user.mkdir()
    (user / "main.c").write_text(SNIPPET_MAIN)
    (user / "CMakeLists.txt").write_text("cmake_minimum_required(VERSION 3.13)\nproject(user C)\n"
                                         "find_package(pzc_firmware REQUIRED)\nadd_executable(app main.c)\n"
                                         "target_link_libraries(app PRIVATE pzc::firmware)\n")
    for args in ([f"-DCMAKE_PREFIX_PATH={tmp_path / 'prefix'}", "-S", ".", "-B", "b"], ["--build", "b"]):
        done = subprocess.run([shutil.which("cmake"), *args], cwd=user, capture_output=True, text=True)
        assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    codes = [int(c) for c in subprocess.run([str(user / "b" / "app")], capture_output=True, text=True,
                                            check=True).stdout.split()]
    model = BitTrueSmc(built.design.fixed_point)
    assert codes == [model.step(20000 + (k * 37) % 9000, 13107 + k % 5, 8796093 + 7036 * (k % 250), 0, 0)
                     for k in range(400)]

    if shutil.which("arm-none-eabi-gcc") is None:
        missing_tool("arm-none-eabi-gcc")
    for command in m4:
        done = _run_as_printed(command, tmp_path)
        assert done.returncode == 0, (command, done.stdout[-2000:], done.stderr[-2000:])
    archive = tmp_path / "build-m4" / "libpzc_firmware.a"
    header = subprocess.run(["arm-none-eabi-readelf", "-h", str(archive)], capture_output=True, text=True,
                            check=True).stdout
    assert "Machine:                           ARM" in header


@pytest.mark.parametrize("compiler", ["gcc", "arm-none-eabi-gcc"])
def test_the_fixed_point_objects_call_nothing_outside_themselves(package, tmp_path, compiler):
    """No libc: at -O2, -O3 and -Os (gcc; the Cortex-M4 build too) the fixed-point object has no
    undefined symbol, so it links with -nostdlib (gcc made the old reset loop a memset call)."""
    if shutil.which(compiler) is None:
        missing_tool(compiler)
    target = ["-mcpu=cortex-m4", "-mthumb"] if compiler.startswith("arm-") else []
    nm = compiler[:-3] + "nm" if compiler.endswith("-gcc") else "nm"
    for opt in ("-O2", "-O3", "-Os"):
        obj = tmp_path / f"pzc{opt}.o"
        subprocess.run([compiler, *STRICT, *target, opt, f"-I{package}", "-c", "-o", str(obj),
                        str(package / "pzc_controller.c")], check=True, capture_output=True)
        undefined = subprocess.run([nm, "-u", str(obj)], check=True, capture_output=True, text=True).stdout.split()
        assert undefined == [], (compiler, opt, undefined)


def _cmake(*args):
    done = subprocess.run([shutil.which("cmake"), *map(str, args)], capture_output=True, text=True)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    return done


def test_cmake_cross_builds_the_package_with_its_toolchain_file(package, tmp_path):
    """The shipped toolchain file configures a bare arm-none-eabi build (CMake's compiler check
    cannot link there) without the double-precision libraries; the archive holds Armv7E-M
    (Cortex-M4) Thumb-2 code."""
    for tool in ("cmake", "arm-none-eabi-gcc"):
        if shutil.which(tool) is None:
            missing_tool(tool)
    build = tmp_path / "m4"
    _cmake("-S", package, "-B", build, f"-DCMAKE_TOOLCHAIN_FILE={package / 'arm-none-eabi.cmake'}",
           "-DPZC_BUILD_F64=OFF", "-DPZC_BUILD_SIMULINK=OFF", "-DPZC_WARNINGS_AS_ERRORS=ON")
    _cmake("--build", build)
    assert (build / "libpzc_firmware.a").is_file() and not (build / "libpzc_firmware_f64.a").exists()
    header = subprocess.run(["arm-none-eabi-readelf", "-h", "-A", str(build / "libpzc_firmware.a")],
                            capture_output=True, text=True, check=True).stdout
    assert "Machine:                           ARM" in header
    assert "Tag_CPU_arch: v7E-M" in header and "Tag_THUMB_ISA_use: Thumb-2" in header  # -mcpu=cortex-m4 -mthumb


def test_the_installed_package_is_found_with_find_package(built, package, tmp_path):
    """cmake --install, then a project that only says find_package(pzc_firmware) and links
    pzc::firmware: it builds, and its DAC codes are the bit-true model's."""
    if shutil.which("cmake") is None:
        missing_tool("cmake")
    build, prefix, app = tmp_path / "b", tmp_path / "prefix", tmp_path / "app"
    _cmake("-S", package, "-B", build)
    _cmake("--build", build)
    _cmake("--install", build, "--prefix", prefix)
    assert (prefix / "lib/cmake/pzc_firmware/pzc_firmwareConfig.cmake").is_file()
    app.mkdir()
    (app / "main.c").write_text(SNIPPET_MAIN)
    (app / "CMakeLists.txt").write_text("cmake_minimum_required(VERSION 3.13)\nproject(app C)\n"
                                        "find_package(pzc_firmware REQUIRED)\nadd_executable(app main.c)\n"
                                        "target_link_libraries(app PRIVATE pzc::firmware)\n")
    _cmake("-S", app, "-B", app / "b", f"-DCMAKE_PREFIX_PATH={prefix}")
    _cmake("--build", app / "b")
    codes = [int(c) for c in subprocess.run([str(app / "b/app")], capture_output=True, text=True, check=True).stdout.split()]
    model = BitTrueSmc(built.design.fixed_point)
    assert codes == [model.step(20000 + (k * 37) % 9000, 13107 + k % 5, 8796093 + 7036 * (k % 250), 0, 0) for k in range(400)]


def test_cmake_builds_the_package_from_an_empty_folder(package, tmp_path):
    cmake = shutil.which("cmake")
    if cmake is None:
        missing_tool("cmake", "the CMakeLists.txt of the package cannot be built here")
    build = tmp_path / "b"
    for cmd in ([cmake, "-S", str(package), "-B", str(build)], [cmake, "--build", str(build)]):
        done = subprocess.run(cmd, capture_output=True, text=True)
        assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    for lib in ("libpzc_firmware.a", "libpzc_firmware_f64.a", "libpzc_simulink.a"):
        assert (build / lib).is_file(), lib


def test_package_as_subdirectory_and_make_fragment_agree_with_the_fmu(built, package, tmp_path):
    """A consumer project links pzc::simulink (CMake, -Werror) and the make fragment's objects; both
    give the FMU's DAC codes for the same hostile SI inputs."""
    records = hostile_records(built.design, n=1500, seed=11)
    text = "".join(" ".join(float.hex(v) if math.isfinite(v) else repr(v) for v in r) + "\n" for r in records)
    fmu = FmuController(built, "smc", use_codes=False)
    want = [fmu.step_si(*r) for r in records]
    fmu.close()

    outputs = {}
    consumer = tmp_path / "consumer"
    consumer.mkdir()
    (consumer / "main.c").write_text(CONSUMER_MAIN)
    cmake = shutil.which("cmake")
    if cmake:
        (consumer / "CMakeLists.txt").write_text(
            "cmake_minimum_required(VERSION 3.13)\nproject(consumer C)\n"
            f"add_subdirectory({package.as_posix()} pzc_firmware)\n"
            "add_executable(consumer main.c)\ntarget_link_libraries(consumer PRIVATE pzc::simulink)\n")
        build = tmp_path / "cb"
        for cmd in ([cmake, "-S", str(consumer), "-B", str(build), "-DPZC_WARNINGS_AS_ERRORS=ON"],
                    [cmake, "--build", str(build)]):
            done = subprocess.run(cmd, capture_output=True, text=True)
            assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
        outputs["cmake"] = build / "consumer"
    (consumer / "Makefile").write_text(
        f"include {package.as_posix()}/pzc_firmware.mk\nCFLAGS := {' '.join(STRICT)}\n"
        "consumer_make: main.o $(PZC_SIMULINK_OBJS) $(PZC_OBJS)\n\t$(CC) -o $@ $^\n"
        "main.o: CPPFLAGS += $(PZC_CPPFLAGS)\n")
    done = subprocess.run(["make", "-C", str(consumer), "consumer_make"], capture_output=True, text=True)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    outputs["make"] = consumer / "consumer_make"
    for how, exe in outputs.items():
        run = subprocess.run([str(exe)], input=text, capture_output=True, text=True, check=True)
        assert [int(x) for x in run.stdout.split()] == want, how
    if cmake is None:  # the make fragment was checked; say loudly that the CMake subdirectory was not
        missing_tool("cmake", "the package as a CMake subdirectory")
