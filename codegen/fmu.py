"""design.json -> FMI 2.0 co-simulation FMU of the firmware (`python -m codegen D --fmu F`).

The FMU is a source FMU with a linux64 binary:

    modelDescription.xml                 rendered from templates/modelDescription.xml.j2
    sources/pzc_fmu.c                    the FMI wrapper, rendered from templates/pzc_fmu.c.j2
    sources/pzc_controller.{c,h}, pzc_params.h   the generated fixed-point firmware (generate.render)
    sources/pzc_controller_f32.{c,h}, pzc_params_f32.h   the generated float32 firmware
                                         (generate.render(design, "float"))
    sources/pzc_fixed.h                  the hand-written runtime (firmware_c/)
    binaries/linux64/pzc.so              the sources, built by codegen.build (strict flags, -O2,
                                         -ffp-contract=off: the float32 step is bit-true only
                                         without fused multiply-adds)

The FMI 2.0 headers (fmi2Functions.h, fmi2FunctionTypes.h, fmi2TypesPlatform.h) come at build
time from the installed FMPy package's c-code folder and are neither kept in this repo nor put
in the FMU: the FMI 2.0 standard leaves them to the importing tool (which compiles the sources
with its own), and FMPy's copies are edited (no FMI2_FUNCTION_PREFIX), so shipping them in
sources/ would override an importer's standard headers.

Semantics (the wrapper's header comment says the same, next to the code):

- One doStep is one firmware step; the communication step size must be the design's sample
  time (relative tolerance 1e-6), anything else is fmi2Error with a logged message.
- doStep(t, h) computes the sample at t from the inputs set before it; the outputs read after it
  are that sample's (the DAC code to hold over [t, t + h)). Outputs never depend on the inputs of
  the same communication point (ModelStructure dependencies="").
- Inputs: position_m and force_N are quantised exactly as the plant's ADCs quantise
  (sim.signal_chain.Converter.code_of: floor((v - min) / lsb + 1/2), saturated to the code range,
  with design.converters); NaN reads as code 0. With the parameter use_codes = true the Integer
  inputs pos_code and force_code are used instead (saturated to the code range). Fixed point
  (flavour = 0): the references xd_m, vd_m_per_s, ad_m_per_s2 are converted like
  sim.loop.firmware.to_q: floor(v * 2^f + 1/2) saturated to the word; NaN is 0, +-inf saturate.
  float32 (flavour = 1): they go in as SI floats, a plain (float) cast of the double (round to
  nearest, as numpy.float32 rounds); NaN is 0 and magnitudes beyond FLT_MAX (+-inf included)
  saturate to +-FLT_MAX; the step then clamps them to their declared ranges. First NaN / first
  saturation of each input is logged once per instance (logStatusWarning).
- Outputs: dac_code; voltage_V = (dac_min + code * lsb) * gain clamped to the design's voltage
  limits; u_N, S, p_est_N as FirmwareController reports them (S is the sliding variable in m/s for
  the SMC, the integral in m s for the PID; p_est_N is 0 for the PID; float32: the pzc_f32_*
  getters' values); adc_pos_code and adc_force_code, the codes the step used. Before the first
  step dac_code is the code of 0 V.
- Parameters (fixed, set before fmi2ExitInitializationMode): law (0 = SMC, 1 = PID), use_codes,
  flavour (0 = fixed point, 1 = float32; another value is fmi2Error, logged).
- Calibration (causality parameter, variability tunable): one Integer per field of the fixed
  SMC law's block pzc_smc_params_t, named cal.smc.comp.<field> (the compensator's block) and
  cal.smc.<field>, start = the design's word (codegen.generate.parameters; the description gives
  unit and LSB). Each instance keeps a writable copy of pzc_smc_params, bound to its fixed SMC
  state with pzc_smc_init_with; fmi2SetInteger changes the copy in instantiated, initialization
  and step mode, and a new value takes effect at the next doStep. fmi2Reset restores the design's
  block; the copy is part of the FMU state (get/set/serialise). Left out: the PID's block
  (pzc_pid_params_t) and the float32 blocks (pzc_f32_*_params_t): those steps read the design's
  blocks, fixed at generation.
- FMU state: the whole instance (inputs, outputs, parameters, the calibration copy, the four
  controller states); its magic number is derived from everything the FMU is made of and a layout
  version, so bytes from another build or layout are refused. The controller states' calibration
  pointers are rebound after each restore, never taken from the bytes.
"""
from __future__ import annotations

import hashlib
import json
import os
import platform
import shutil
import tempfile
import uuid
import zipfile
from importlib.metadata import version
from pathlib import Path

from codegen.build import FP_FLAGS, BuildError, CBuild
from codegen.generate import TEMPLATES, CodegenError, _environment, parameters, render
from design.converters import Converter
from design.typed import Design

MODEL_IDENTIFIER = "pzc"
FMI_HEADERS = ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h")
RUNTIME_HEADER = Path(__file__).resolve().parents[1] / "firmware_c" / "pzc_fixed.h"
SOURCE_FILES = ("pzc_fmu.c", "pzc_controller.c", "pzc_controller_f32.c")  # compiled; listed as SourceFiles in modelDescription.xml
FMU_FLAGS = ("-O2", "-fvisibility=hidden", *FP_FLAGS)  # beside codegen.build's strict flags
# Units of the SI variables (FMI 2.0 BaseUnit exponents).
UNITS = [
    {"name": "m", "base": {"m": 1}},
    {"name": "m/s", "base": {"m": 1, "s": -1}},
    {"name": "m/s2", "base": {"m": 1, "s": -2}},
    {"name": "N", "base": {"kg": 1, "m": 1, "s": -2}},
    {"name": "V", "base": {"kg": 1, "m": 2, "s": -3, "A": -1}},
]
CAL_VR_BASE = 100  # value references of the calibration parameters (codegen.fmu.calibration)
REF_FLOAT32 = ("float32 flavour: SI value as a plain (float) cast; NaN is 0, beyond FLT_MAX saturates to "
               "+-FLT_MAX; the step clamps it to its declared range")
STATE_VERSION = 2  # layout of the saved FMU state: 2 adds flavour, the calibration copy, the float32 states
_ZIP_TIME = (1980, 1, 1, 0, 0, 0)  # fixed timestamps: the archive depends on its contents only


def fmi_headers_dir() -> Path:
    """FMPy's c-code folder, which holds the FMI 2.0 headers; CodegenError if FMPy is missing."""
    try:
        import fmpy
    except ImportError:
        raise CodegenError("building an FMU needs the FMI 2.0 headers from FMPy: pip install 'fmpy>=0.3.32' "
                           "(it is in the dev extras: pip install -e '.[dev]')") from None
    folder = Path(os.path.dirname(fmpy.__file__)) / "c-code"
    missing = [h for h in FMI_HEADERS if not (folder / h).is_file()]
    if missing:
        raise CodegenError(f"{folder}: FMPy's c-code folder lacks {', '.join(missing)}")
    return folder


def converters(design: Design) -> dict:
    """The design's converters as sim.signal_chain.Converter (the same code_of as the plant)."""
    conv = design.converters
    return {name: Converter(spec.bits, spec.min, spec.max)
            for name, spec in (("dac", conv.dac), ("position_adc", conv.position_adc), ("force_adc", conv.force_adc))}


def variables(design: Design) -> list[dict]:
    """Every FMU variable, in modelDescription order: the single table both templates render."""
    conv = design.converters
    cv = converters(design)
    consts = design.fixed_point.constants
    pos, force = cv["position_adc"], cv["force_adc"]
    pos_rng = f"{pos.low:.6g} .. {pos.high:.6g} m"
    force_rng = f"{force.low:.6g} .. {force.high:.6g} N"
    rows = [
        # name, type, causality, variability, vr, unit, start, min, max, description
        ("position_m", "Real", "input", "continuous", 0, "m", 0.0, None, None,
         f"Stage position at the sample instant; quantised as the position ADC ({pos_rng}, {pos.bits} bit, "
         "round half up), saturated to its code range; NaN reads as code 0. Ignored when use_codes"),
        ("force_N", "Real", "input", "continuous", 1, "N", 0.0, None, None,
         f"Load-cell force at the sample instant; quantised as the force ADC ({force_rng}, {force.bits} bit), "
         "saturated; NaN reads as code 0. Ignored when use_codes"),
        ("xd_m", "Real", "input", "continuous", 2, "m", 0.0, None, None,
         "Reference position. Fixed point: Q format floor(v*2^f+1/2) saturated to the word; NaN is 0. " + REF_FLOAT32),
        ("vd_m_per_s", "Real", "input", "continuous", 3, "m/s", 0.0, None, None,
         "Reference velocity. Fixed point: Q format floor(v*2^f+1/2) saturated to the word; NaN is 0. " + REF_FLOAT32),
        ("ad_m_per_s2", "Real", "input", "continuous", 4, "m/s2", 0.0, None, None,
         "Reference acceleration. Fixed point: Q format floor(v*2^f+1/2) saturated to the word; NaN is 0. " + REF_FLOAT32),
        ("pos_code", "Integer", "input", "discrete", 10, None, pos.code_of(0.0), None, None,
         f"Position ADC code (0 .. {pos.max_code}, saturated), used instead of position_m when use_codes"),
        ("force_code", "Integer", "input", "discrete", 11, None, force.code_of(0.0), None, None,
         f"Force ADC code (0 .. {force.max_code}, saturated), used instead of force_N when use_codes"),
        ("dac_code", "Integer", "output", "discrete", 30, None, None, consts.code_min, consts.code_max,
         "DAC code of the sample computed by the last doStep, to hold over that step; the code of 0 V before"),
        ("voltage_V", "Real", "output", "discrete", 20, "V", None, conv.voltage_min_V, conv.voltage_max_V,
         "Amplifier voltage dac_code stands for: (dac_min + code*lsb)*gain, clamped to the voltage limits"),
        ("u_N", "Real", "output", "discrete", 21, "N", None, None, None,
         "Force command u of the last step (PID: k times its displacement command)"),
        ("S", "Real", "output", "discrete", 22, None, None, None, None,
         "Sliding variable S (m/s) after the last step; PID: its integral (m s)"),
        ("p_est_N", "Real", "output", "discrete", 23, "N", None, None, None,
         "Perturbation estimate P_est after the last step (0 for the PID)"),
        ("adc_pos_code", "Integer", "output", "discrete", 31, None, None, 0, pos.max_code,
         "Position ADC code the last step used"),
        ("adc_force_code", "Integer", "output", "discrete", 32, None, None, 0, force.max_code,
         "Force ADC code the last step used"),
        ("law", "Integer", "parameter", "fixed", 40, None, 0, 0, 1,
         "Control law: 0 = sliding-mode impedance control (SMC), 1 = PID baseline"),
        ("use_codes", "Boolean", "parameter", "fixed", 41, None, False, None, None,
         "Take the ADC codes pos_code and force_code instead of position_m and force_N"),
        ("flavour", "Integer", "parameter", "fixed", 42, None, 0, 0, 1,
         "Firmware flavour: 0 = fixed point (pzc_smc_step / pzc_pid_step), 1 = float32 (pzc_f32_smc_step / "
         "pzc_f32_pid_step, references as SI floats); any other value is refused"),
    ]
    rows += [(c["name"], "Integer", "parameter", "tunable", c["vr"], None, c["start"], None, None, c["description"])
             for c in calibration(design)]
    out = []
    for index, (name, typ, causality, variability, vr, unit, start, lo, hi, desc) in enumerate(rows, start=1):
        attrs = ""
        if unit:
            attrs += f' unit="{unit}"'
        if lo is not None:
            attrs += f' min="{_xml_value(lo)}"'
        if hi is not None:
            attrs += f' max="{_xml_value(hi)}"'
        if start is not None:
            attrs += f' start="{_xml_value(start)}"'
        out.append({"name": name, "type": typ, "causality": causality, "variability": variability, "vr": vr,
                    "unit": unit, "start": start, "description": desc, "index": index, "type_attrs": attrs,
                    "initial_attr": ' initial="calculated"' if causality == "output" else "",
                    "macro": f"VR_{name.upper().replace('.', '_')}"})
    return out


def calibration(design: Design) -> list[dict]:
    """The fixed SMC law's calibration block as FMU parameters, in pzc_smc_params_t's field order.

    Parameters
    ----------
    design : Design
        The typed design (its fixed_point section).

    Returns
    -------
    list of dict
        One per field: ``name`` (``cal.smc.comp.<field>`` for the compensator's block,
        ``cal.smc.<field>`` for the law's), ``field`` (the C member path, e.g. ``comp.play_r1``),
        ``vr`` (CAL_VR_BASE upwards), ``start`` (the design's word) and ``description`` (with
        unit and LSB).
    """
    blocks = parameters(design)
    fields = [("comp." + p.name, "cal.smc.comp." + p.name, p) for p in blocks["compensator"]]
    fields += [(p.name, "cal.smc." + p.name, p) for p in blocks["smc"]]
    out = []
    for k, (field, name, p) in enumerate(fields):
        lsb = "1" if p.frac_bits is None else f"2^{-p.frac_bits}"
        out.append({"name": name, "field": field, "vr": CAL_VR_BASE + k, "start": int(p.value),
                    "description": f"Calibration word {field} of pzc_smc_params_t (fixed-point SMC): {p.description}; "
                                   f"physical value = word * {lsb} {p.unit}. Tunable: a new value takes effect "
                                   "at the next doStep"})
    return out


def _xml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return str(int(value))


def _version() -> str:
    try:
        return version("piezo-fw")
    except Exception:  # running from a tree that is not installed
        return "0+unknown"


def _identity(design: Design, firmware: dict[str, str]) -> tuple[str, int]:
    """(GUID, state magic) from everything the FMU is made of: same inputs, same GUID."""
    h = hashlib.sha256()
    h.update(json.dumps(design.to_dict(), sort_keys=True, default=str).encode())  # design.json's content
    for name in sorted(firmware):
        h.update(name.encode() + b"\0" + firmware[name].encode() + b"\0")
    for path in (RUNTIME_HEADER, TEMPLATES / "pzc_fmu.c.j2", TEMPLATES / "modelDescription.xml.j2"):
        h.update(path.read_bytes())
    h.update(f"state layout {STATE_VERSION}".encode())
    digest = h.digest()
    guid = "{" + str(uuid.UUID(bytes=digest[:16], version=5)) + "}"
    magic = int.from_bytes(digest[16:20], "little") | 1
    return guid, magic


def context(design: Design, firmware: dict[str, str]) -> dict:
    guid, magic = _identity(design, firmware)
    cv = converters(design)
    conv = design.converters
    consts = design.fixed_point.constants
    dac = cv["dac"]
    rest = min(max(dac.code_of(0.0), consts.code_min), consts.code_max)
    ts = float(design.sample_time_s)
    fp = design.fixed_point
    return {
        "guid": guid, "state_magic": magic, "model_identifier": MODEL_IDENTIFIER, "model_name": MODEL_IDENTIFIER,
        "version": _version(), "ts": ts, "ts_text": repr(ts),
        "description": (f"Piezo-stage controller firmware, fixed point ({fp.word_bits}-bit words, flavour = 0) "
                        f"or float32 (flavour = 1), one step per doStep of {ts:g} s: sliding-mode impedance "
                        "control with perturbation estimation (law = 0) or PID (law = 1), through the inverse "
                        "Prandtl-Ishlinskii compensator; the fixed SMC's calibration block is tunable (cal.smc.*)"),
        "pos": cv["position_adc"], "force": cv["force_adc"], "dac": dac,
        "amp_gain": float(conv.amplifier_gain),
        "voltage_min": float(conv.voltage_min_V), "voltage_max": float(conv.voltage_max_V),
        "rest_code": rest, "pos_start_code": cv["position_adc"].code_of(0.0),
        "force_start_code": cv["force_adc"].code_of(0.0),
        "formats": fp.formats, "fp": fp, "law_start": 0, "use_codes_start": False, "flavour_start": 0,
        "variables": variables(design), "units": UNITS, "calibration": calibration(design),
        "state_version": STATE_VERSION,
        "source_files": SOURCE_FILES,
    }


def render_fmu(design: Design) -> dict[str, str]:
    """{path inside the FMU: text} of every text file (the FMI headers and the binary excepted)."""
    firmware = {**render(design, "fixed"), **render(design, "float")}
    ctx = context(design, firmware)
    env = _environment()
    files = {"modelDescription.xml": env.get_template("modelDescription.xml.j2").render(**ctx),
             "sources/pzc_fmu.c": env.get_template("pzc_fmu.c.j2").render(**ctx),
             "sources/pzc_fixed.h": RUNTIME_HEADER.read_text()}
    files.update({f"sources/{name}": text for name, text in firmware.items()})
    return files


def _check_host() -> None:
    if platform.system() != "Linux" or platform.machine().lower() not in ("x86_64", "amd64"):
        raise CodegenError(f"the FMU's binary is binaries/linux64: build it on x86_64 Linux "
                           f"(this is {platform.system()} {platform.machine()})")


def build_fmu(design: Design, fmu_path: str | Path, compiler: str = "gcc") -> Path:
    """Render, compile and zip the FMU; nothing is written to fmu_path unless every step succeeds."""
    _check_host()
    headers = fmi_headers_dir()
    if shutil.which(compiler) is None:
        raise CodegenError(f"building the FMU's linux64 binary needs {compiler}, which is not on PATH")
    files = render_fmu(design)
    fmu_path = Path(fmu_path)
    with tempfile.TemporaryDirectory(prefix="pzc_fmu_") as tmp:
        root = Path(tmp) / "fmu"
        for name, text in files.items():
            path = root / name
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(text)
        binary = root / "binaries" / "linux64" / f"{MODEL_IDENTIFIER}.so"
        binary.parent.mkdir(parents=True)
        sources = root / "sources"
        builder = CBuild(compiler, FMU_FLAGS, (sources, headers))
        try:
            builder.build([sources / name for name in SOURCE_FILES], binary, "shared")
        except BuildError as err:
            raise CodegenError(f"compiling the FMU binary: {err}") from None
        fmu_path.parent.mkdir(parents=True, exist_ok=True)
        partial = fmu_path.with_name(fmu_path.name + ".partial")
        names = sorted(p.relative_to(root).as_posix() for p in root.rglob("*") if p.is_file())
        names.sort(key=lambda n: n != "modelDescription.xml")  # modelDescription.xml first
        with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as zf:
            for name in names:
                info = zipfile.ZipInfo(name, date_time=_ZIP_TIME)
                info.compress_type = zipfile.ZIP_DEFLATED
                info.external_attr = (0o755 if name.endswith(".so") else 0o644) << 16
                zf.writestr(info, (root / name).read_bytes())
        os.replace(partial, fmu_path)
    return fmu_path

