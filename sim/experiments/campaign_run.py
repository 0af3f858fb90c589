"""What a campaign worker runs: one (draw, controller) closed loop, and its row of metrics.

The worker needs no shared file system: the client ships each design (design.json's bytes) and
firmware library (the .so's bytes) once, keyed by sha256, in a `FirmwarePlugin` that Dask installs
on every worker, also on one that joins or restarts later (or through `install` as a process
pool's initializer). A worker writes a library to a temporary file and loads it once, on the
first run that needs it.

A row's metrics (`METRICS`) are `sim.loop.closed_loop.metrics` (um, N, fractions) and:
max |S|/phi (SMC), max |P_est| (N, SMC), the steps with any firmware state word at its clamp
(fixed-point firmware: `sim.loop.firmware_replay.clamped_steps`), and the divergence flag: any
non-finite signal, or e_max (|x - xd| after the settling time) above the campaign's limit.

Every flavour's run stops at the first sample after the settling time whose |x - xd| is above
the limit or not finite (stop_beyond_m of `run_firmware_loop` for the firmware, of
`run_closed_loop` for the Python float laws): the rest would cost steps and say nothing more.
A diverged row's metrics are then of the run up to that sample (its e_max just above the
limit; `steps` says how far it ran, and `divergence` when it stopped); up to there the run is
the full run's, sample for sample.
"""
from __future__ import annotations

import hashlib
import json
import math
import os
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from distributed import WorkerPlugin

from design.laws import PidFloat, SmcFloat
from design.typed import Design
from sim.loop.closed_loop import metrics, run_closed_loop
from sim.loop.fast_loop import run_firmware_loop
from sim.loop.firmware import Firmware, FirmwareController
from sim.loop.firmware_replay import clamped_steps
from sim.plant.scenario import load_scenario
from sim.plant.signals import sample_times

LAWS = ("smc", "pid")
# C firmware fixed point / double / float32 / the Python float reference
FLAVOURS = ("fixed", "double", "float32", "float")
FIRMWARE_FLAVOUR = {"float32": "float"}  # a campaign flavour -> FirmwareController's name for it
# Every law-flavour name, in `python -m sim campaign --controllers` and `python -m sim run --controller`
CONTROLLER_KINDS = tuple(f"{law}-{flavour}" for law in LAWS for flavour in FLAVOURS)
METRICS = ("e_max_um", "rms_um", "free_motion_rms_um", "free_motion_e_max_um", "impedance_realisation_rms_um",
           "impedance_realisation_max_um", "peak_contact_force_N", "contact_fraction", "voltage_saturated_fraction",
           "max_abs_s_over_phi", "max_abs_p_est_N", "clamped_steps")
UNITS = {"e_max_um": "um", "rms_um": "um", "free_motion_rms_um": "um", "free_motion_e_max_um": "um",
         "impedance_realisation_rms_um": "um", "impedance_realisation_max_um": "um", "peak_contact_force_N": "N",
         "contact_fraction": "", "voltage_saturated_fraction": "", "max_abs_s_over_phi": "",
         "max_abs_p_est_N": "N", "clamped_steps": "steps"}
SETTLE_S = 0.5  # sim.loop.closed_loop.metrics leaves the first 0.5 s out
SIGNALS_CHECKED = ("position", "velocity", "contact_force", "volts", "u", "s", "p_est")


@dataclass(frozen=True)
class ControllerSpec:
    """One campaign controller: its name, law, flavour and the design and library it runs (by sha256)."""

    name: str
    law: str
    flavour: str
    design_sha: str
    library_sha: str | None
    design_path: str
    library_path: str | None

    def to_dict(self) -> dict:
        """The spec as JSON-ready values.

        Returns
        -------
        dict
            name, law, flavour, design and library paths and sha256 digests.
        """
        return {"name": self.name, "law": self.law, "flavour": self.flavour, "design": self.design_path,
                "design_sha256": self.design_sha, "library": self.library_path, "library_sha256": self.library_sha}


def sha256(data: bytes) -> str:
    """The hex sha256 of some bytes.

    Parameters
    ----------
    data : bytes
        Content.

    Returns
    -------
    str
        64 hex digits.
    """
    return hashlib.sha256(data).hexdigest()


_PAYLOAD: dict[str, bytes] = {}  # sha256 -> design.json or library bytes, in this process
_LOADED: dict[str, object] = {}  # sha256 -> Design or Firmware, loaded once per process
_TEMP: list[Path] = []


def install(payload: dict[str, bytes], warm: tuple = ()) -> None:
    """Make designs and libraries available in this process (a worker, a pool process or the client).

    Parameters
    ----------
    payload : dict of str to bytes
        sha256 -> the bytes of a design.json or of a firmware library.
    warm : tuple of ControllerSpec
        Controllers whose closed loops to compile now (numba, about 2 s per law and library), so
        that the first runs do not pay for it (the benchmark's timing).
    """
    for key, data in payload.items():
        if sha256(data) != key:
            raise ValueError(f"payload entry {key[:12]} does not match its sha256")
        _PAYLOAD.setdefault(key, data)
    if warm:
        _warm_up(warm)


class FirmwarePlugin(WorkerPlugin):
    """Ships the designs and firmware libraries to every worker, once (also to workers that join later).

    Parameters
    ----------
    payload : dict of str to bytes
        sha256 -> design.json or library bytes.
    warm : tuple of ControllerSpec
        Controllers whose closed loops to compile when installed (see `install`).
    """

    def __init__(self, payload: dict[str, bytes], warm: tuple = ()):
        self.payload, self.warm = payload, warm

    def setup(self, worker) -> None:
        """Install the payload in the worker's process.

        Parameters
        ----------
        worker : distributed.Worker
            The worker (unused: the payload goes into the process's module state).
        """
        install(self.payload, self.warm)


def design_of(sha: str) -> Design:
    """The design with this sha256, parsed once per process.

    Parameters
    ----------
    sha : str
        sha256 of its design.json bytes (installed by `install`).

    Returns
    -------
    Design
        The typed design.
    """
    if sha not in _LOADED:
        _LOADED[sha] = Design.from_dict(json.loads(_bytes(sha)), fixed_point_required=False)  # the file boundary
    return _LOADED[sha]


def firmware_of(sha: str) -> Firmware:
    """The firmware library with this sha256: written to a temporary file and loaded once per process.

    Parameters
    ----------
    sha : str
        sha256 of the library's bytes (installed by `install`).

    Returns
    -------
    Firmware
        The loaded library.
    """
    if sha not in _LOADED:
        if not _TEMP:
            _TEMP.append(Path(tempfile.mkdtemp(prefix=f"pzc-campaign-{os.getpid()}-")))
        path = _TEMP[0] / f"libpzc-{sha[:16]}.so"
        path.write_bytes(_bytes(sha))
        _LOADED[sha] = Firmware(path)
    return _LOADED[sha]


def run_row(draw: int, spec: ControllerSpec, scenario, limit_um: float) -> dict:
    """Run one draw with one controller and measure it; a run that raises gives a failed row.

    Parameters
    ----------
    draw : int
        The draw's index.
    spec : ControllerSpec
        The controller.
    scenario : Scenario
        The draw's scenario.
    limit_um : float
        Divergence limit on |x - xd| after the settling time (um).

    Returns
    -------
    dict
        draw, controller, status ("ok" or "failed"), error (None, or the exception's type and
        message), diverged (bool; None if failed), divergence (why, or ""), steps, every metric
        of `METRICS` (None where it does not apply, or if the run failed; NaN only if computed so), and
        clamped_words, wall_s and cpu_s (s; CPU time of the thread that ran it) and worker (host:pid), which the
        client keeps out of the results table.
    """
    start, cpu = time.perf_counter(), time.thread_time()
    row = {"draw": int(draw), "controller": spec.name}
    try:
        row.update(status="ok", error=None, **measure(spec, scenario, limit_um))
    except Exception as err:  # noqa: BLE001 -- a draw that raises is a failed row, never a lost one
        message = " ".join(str(err).split())[:500]
        row.update(status="failed", error=f"{type(err).__name__}: {message}", diverged=None, divergence="",
                   steps=None, clamped_words="", **dict.fromkeys(METRICS))
    row["wall_s"] = time.perf_counter() - start
    row["cpu_s"] = time.thread_time() - cpu
    row["worker"] = f"{os.uname().nodename}:{os.getpid()}"
    return row


def measure(spec: ControllerSpec, scenario, limit_um: float) -> dict:
    """The closed loop of one controller on one scenario, and its metrics.

    Parameters
    ----------
    spec : ControllerSpec
        The controller (its design and library installed in this process).
    scenario : Scenario
        The plant and the run.
    limit_um : float
        Divergence limit (um).

    Returns
    -------
    dict
        diverged, divergence, steps, clamped_words and the `METRICS`.
    """
    design = design_of(spec.design_sha)
    controller = None
    if spec.flavour == "float":
        run = run_closed_loop(scenario, SmcFloat(design) if spec.law == "smc" else PidFloat(design), progress=False,
                              stop_beyond_m=limit_um * 1e-6, settle_s=SETTLE_S)
    else:
        controller = FirmwareController(design, spec.law, FIRMWARE_FLAVOUR.get(spec.flavour, spec.flavour),
                                        firmware_of(spec.library_sha))
        run = run_firmware_loop(scenario, controller, stop_beyond_m=limit_um * 1e-6, settle_s=SETTLE_S)
    with np.errstate(all="ignore"):
        m = metrics(run, design)
        smc = spec.law == "smc"
        m["max_abs_s_over_phi"] = float(np.max(np.abs(run["s"]))) / design.smc.phi if smc else None
        m["max_abs_p_est_N"] = float(np.max(np.abs(run["p_est"]))) if smc else None
    clamped, words = (None, {}) if spec.flavour != "fixed" else clamped_steps(run, controller, design)
    m["clamped_steps"] = clamped
    divergence = divergence_reason(run, m["e_max_um"], limit_um)
    if len(run["time"]) < len(sample_times(scenario)):  # the loop stopped at the limit
        divergence += f"; run stopped there, at t = {run['time'][-1]:.4f} s"
    return {"diverged": bool(divergence), "divergence": divergence, "steps": len(run["time"]),
            "clamped_words": ",".join(f"{k}:{v}" for k, v in words.items()), **{k: m[k] for k in METRICS}}


def divergence_reason(run: dict, e_max_um: float, limit_um: float) -> str:
    """Why a run has diverged, or "" if it has not.

    Parameters
    ----------
    run : dict
        The closed-loop run (its position, velocity, contact_force, volts, u, s and p_est are checked).
    e_max_um : float
        max |x - xd| after the settling time (um), `metrics`' e_max_um.
    limit_um : float
        The campaign's divergence limit (um).

    Returns
    -------
    str
        "non-finite <signals>", "|x - xd| reaches ... um, above the limit ... um", or "".
    """
    bad = [name for name in SIGNALS_CHECKED if not np.all(np.isfinite(run[name]))]
    if bad:
        return f"non-finite {', '.join(bad)}"
    if not e_max_um <= limit_um:
        return f"|x - xd| reaches {e_max_um:.4g} um, above the limit {limit_um:g} um"
    return ""


def _bytes(sha: str) -> bytes:
    if sha not in _PAYLOAD:
        raise RuntimeError(f"design or library {sha[:12]} was not shipped to this worker (install it first)")
    return _PAYLOAD[sha]


def _warm_up(specs) -> None:
    """Compile the closed loops of these controllers: each runs a 0.6 s draw of table2 once."""
    scenario = load_scenario("table2").replace(run={"duration_s": 0.6})
    for spec in specs:
        row = run_row(0, spec, scenario, math.inf)
        if row["status"] != "ok":
            raise RuntimeError(f"warming up {spec.name} failed: {row['error']}")
