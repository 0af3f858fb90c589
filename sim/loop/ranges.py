"""Simulated ranges: the largest magnitude of each fixed-point class in a float closed-loop run.

The fixed-point design records them beside its worst-case ranges (and stops if one exceeds
them); `build_design` takes this function as its `simulate` callable, because design/ does not
run the plant.
"""
from __future__ import annotations

from design.laws import PidFloat, SmcFloat
from design.numerics import round_up
from design.typed import Design, typed_design
from sim.loop.closed_loop import run_closed_loop, scenario_for_design
from sim.plant.scenario import Scenario, load_scenario


SIMULATED_BITS = 24  # significand bits of a simulated maximum (see the end of simulated_ranges)


def simulated_ranges(design: Design, seconds: float, scenario: Scenario | None = None) -> dict[str, float]:
    """Largest magnitudes per class seen in a float run of the table2 scenario (made to match the design).

    Parameters
    ----------
    design : Design
        The float design (`design.pipeline.build_design` before its fixed-point part; no
        `fixed_point` section needed).
    seconds : float
        Length of the table2 run (s).
    scenario : Scenario, optional
        The run's plant and reference: table2 if None; `python -m sim design` gives table2 on
        the spec's stage (`sim.plant.stage.stage_scenario`).

    Returns
    -------
    dict of str to float
        Largest magnitude per class: position (m), velocity (m/s), acceleration (m/s^2), force
        (N), sliding (m/s) from the SMC run, integral (m s) from the PID run.
    """
    design = typed_design(design)
    # table2's plant and reference at the design's sample time and through its converters
    base = load_scenario("table2") if scenario is None else scenario
    scenario = scenario_for_design(base.replace(run={"duration_s": seconds}), design)
    seen = {"position": 0.0, "velocity": 0.0, "acceleration": 0.0, "force": 0.0, "sliding": 0.0, "integral": 0.0}

    class Recording(SmcFloat):
        def step(self, *args):
            code = super().step(*args)
            seen["position"] = max(seen["position"], abs(self.x_hat))
            seen["velocity"] = max(seen["velocity"], abs(self.v_hat))
            seen["acceleration"] = max(seen["acceleration"], abs(self.a_hat))
            seen["force"] = max(seen["force"], abs(self.u), abs(self.p_est), abs(self.fe))
            seen["sliding"] = max(seen["sliding"], abs(self.s))
            return code

    class RecordingPid(PidFloat):
        def step(self, *args):
            code = super().step(*args)
            seen["integral"] = max(seen["integral"], abs(self.integral))
            return code

    run_closed_loop(scenario, Recording(design), progress=False)
    run_closed_loop(scenario, RecordingPid(design), progress=False)
    # The plant's integration (eigendecompositions, libm) moves a maximum's last bits from one
    # CPU to another; rounded up to 24 bits it stays a bound and is the same on every machine
    # unless the noise (~1e-15 relative) straddles a grid point 6e-8 apart (odds ~1e-8 each).
    return {name: round_up(value, SIMULATED_BITS) for name, value in seen.items()}
