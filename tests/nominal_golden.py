"""The nominal plant's outputs, fingerprinted: every new scenario key at its default must give them.

`nominal_runs()` runs the plant with every key at its default (open loop, the per-sample API,
a closed loop with a simple deterministic controller, the references). The fingerprints in
tests/data/nominal_plant.json were written by this module on the main branch before the plant
effects of issue 14 existed (commit 98588ce):

    .venv/bin/python -m tests.nominal_golden tests/data/nominal_plant.json

A fingerprint is the SHA-256 of the array's bytes, with entries (`SPOTS`, then `EVEN_SPOTS`
evenly spaced ones), the array's largest magnitude and its sum in float.hex form. The SHA-256
holds only on a machine whose BLAS and libm give the same last bits as the one that wrote it
(the plant's closed forms use eigendecompositions and exp); elsewhere the test compares the
entries and the sum within a tolerance stated in ulps (tests/test_plant_effects.py). The file was
rewritten with the spots, scale and sum at issue 23, on this code (whose hysteresis sums its
dead zones without BLAS); the earlier fingerprints of commit 98588ce agree with it within 3 ulps
of each array's scale.
"""
from __future__ import annotations

import hashlib
import json
import sys

import numpy as np

from sim.loop.closed_loop import run_closed_loop
from sim.plant.identification import drive
from sim.plant.model import Plant
from sim.plant.scenario import load_scenario
from sim.plant.signals import excitation_voltage, reference, sample_times

SPOTS = (0, 1, 17, 500, 1234, -1)
EVEN_SPOTS = 32


class Integrator:
    """A deterministic controller for the fingerprint: feedforward plus an integral term, in floats."""

    def __init__(self, plant):
        self.pa, self.dac = plant.position_adc, plant.dac
        self.u = self.s = self.p_est = 0.0

    def reset(self):
        self.integral = 0.0

    def step(self, pos_code, force_code, xd, vd, ad):
        x = self.pa.low + pos_code * self.pa.lsb
        self.integral += (xd - x) * 1e4
        volts = xd / 0.25e-6 + self.integral + 1e-3 * force_code
        self.u, self.s = volts, self.integral
        return self.dac.code_of(volts / 10.0)


def nominal_runs() -> dict[str, np.ndarray]:
    """Arrays of the nominal plant: open loop, per-sample API, closed loop, references.

    Returns
    -------
    dict of str to numpy.ndarray
        Name -> array.
    """
    out = {}
    table2 = load_scenario("table2").replace(run={"duration_s": 0.3})
    run = Plant(table2).run_voltages(excitation_voltage(table2, sample_times(table2)))
    for key, value in run.items():
        out[f"openloop.{key}"] = value
    ident = load_scenario("identification").replace(run={"duration_s": 0.5})
    run = drive(Plant(ident), excitation_voltage(ident, sample_times(ident)))
    for key in ("position", "measured_position", "hysteresis"):
        out[f"identification.{key}"] = run[key]
    creep = load_scenario("creep").replace(run={"duration_s": 3.0})
    run = Plant(creep, constant_temperature=55.0).run_voltages(excitation_voltage(creep, sample_times(creep)))
    out["creep.position"] = run["position"]
    plant = Plant(table2)
    positions = []
    for v in excitation_voltage(table2, sample_times(table2)):
        plant.apply_voltage(v)
        positions.append((plant.position, plant.velocity, plant.contact_force, *plant.measure()))
    out["api"] = np.array(positions)
    for name in ("table2", "saturation"):
        s = load_scenario(name).replace(run={"duration_s": 0.6})
        loop = run_closed_loop(s, Integrator(Plant(s)), progress=False)
        for key, value in loop.items():
            out[f"closed.{name}.{key}"] = value
        out[f"reference.{name}"] = np.array(reference(s, sample_times(s)))
    return out


def spot_indices(size: int) -> list[int]:
    """The flat indices fingerprinted: SPOTS, then EVEN_SPOTS evenly spaced (none if empty)."""
    if not size:
        return []
    return [i % size for i in SPOTS] + np.linspace(0, size - 1, EVEN_SPOTS).astype(int).tolist()


def fingerprint(array: np.ndarray) -> dict:
    """SHA-256 of an array's bytes (with its dtype and shape); entries, scale and sum in float.hex."""
    a = np.ascontiguousarray(array)
    flat = a.reshape(-1).astype(float)
    finite = flat[np.isfinite(flat)]
    return {"sha256": hashlib.sha256(f"{a.dtype}{a.shape}".encode() + a.tobytes()).hexdigest(),
            "spots": [float(flat[i]).hex() for i in spot_indices(flat.size)],
            "scale": float(np.max(np.abs(finite), initial=0.0)).hex(),
            "sum": float(np.sum(finite)).hex(), "size": int(flat.size),
            "integral": bool(np.all(finite == np.round(finite)))}


def main(path: str) -> None:
    data = {name: fingerprint(a) for name, a in nominal_runs().items()}
    with open(path, "w") as handle:
        json.dump(data, handle, indent=1, sort_keys=True)
        handle.write("\n")


if __name__ == "__main__":
    main(sys.argv[1])
