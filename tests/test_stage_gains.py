"""Gains that scale with the stage (issue 26, step 2): the "stage" gain sets.

The checks are the properties the rules promise (design/scaling.py), in the units of the laws
(docs/laws.md, 2.6: the sliding loop's linear corner is (lambda + gamma / phi) / m), and the
fault they exist for: the paper's gains on a 0.05 kg stage put that corner beyond the sample
rate.
"""
from __future__ import annotations

import math

import pytest

from design.pi_model import PIModel
from design.pipeline import build_design
from design.spec import load_spec
from sim.loop.tuning import stage_start, tuned_spec_toml

MODEL = PIModel(r=[0.0, 0.2, 0.4], w=[0.5, 0.3, 0.2], d=[0.0], s=[1.0], input_offset=0.0, input_scale=100.0,
                output_scale=15e-6)


def _spec(tmp_path, text: str):
    path = tmp_path / "stage.toml"
    path.write_text('extends = "defaults"\n' + text)
    return load_spec(path)


def _corner(m, smc):
    """The sliding loop's linear corner (rad/s), docs/laws.md 2.6."""
    return (smc["lambda"] + smc["gamma"] / smc["phi"]) / m


ISSUE_STAGE = """[stage]
mass_kg = 0.05
damping_Ns_per_m = 31.6
stiffness_N_per_m = 2e6
travel_um = 15.0
working_min_um = 1.5
working_max_um = 12.0
[sampling]
sample_time_s = 5e-5
"""


def test_a_spec_of_its_own_stage_gets_gains_of_its_own_stage(tmp_path):
    spec = _spec(tmp_path, ISSUE_STAGE)
    design = build_design(spec, MODEL, fixed_point=False)
    assert design.smc.gain_set == "stage" and design.pid.gain_set == "stage"
    assert design.impedance.mb == 0.05  # the stage's mass, not Table 1's 0.8 kg
    nyquist = math.pi / spec.sampling.sample_time_s
    # the fault the rules exist for: the paper's gains (the [tuned] and Table 1 defaults) on this stage
    for section in (spec.tuned, spec.smc_table1):
        paper = {"lambda": section.lambda_Ns_per_m, "gamma": section.gamma_N, "phi": section.phi_m_per_s}
        assert _corner(0.05, paper) > nyquist
    corner = _corner(0.05, {"lambda": design.smc.lambda_, "gamma": design.smc.gamma, "phi": design.smc.phi})
    wt = math.sqrt(design.impedance.kb / design.impedance.mb)
    assert corner == pytest.approx(wt / 10, rel=1e-12) and corner < 0.1 * nyquist
    assert design.impedance.damping_ratio == pytest.approx(0.7, rel=1e-12)
    assert design.observer.bandwidth_Hz <= 0.1 / spec.sampling.sample_time_s


def test_the_rules_give_the_paper_stage_about_its_tuned_pid_and_table1_stays_a_named_set(tmp_path):
    paper = _spec(tmp_path, "")
    pid = paper.pid_gains
    assert paper.controller.pid_gain_set == "stage"
    assert pid.kp == pytest.approx(0.107, rel=0.1) and pid.ki_per_s == pytest.approx(25.7, rel=0.1)  # the robust set
    assert paper.stage_gains["impedance"]["kb"] == pytest.approx(1e5, rel=1e-12)  # Table 1's kb = k / 3
    table1 = build_design(paper.replace(controller={"gain_set": "table1"}), MODEL, fixed_point=False)
    assert (table1.smc.lambda_, table1.smc.gamma, table1.smc.phi) == (0.3, 250.0, 0.05)
    assert (table1.impedance.mb, table1.impedance.kb) == (0.8, 1e5)


def test_tuning_a_stage_spec_starts_from_its_gains_and_selects_the_tuned_sets(tmp_path):
    spec = _spec(tmp_path, ISSUE_STAGE)
    start, pinned = stage_start(spec)
    derived = spec.stage_gains
    assert start.tuned.lambda_Ns_per_m == derived["smc"]["lambda"] and start.pid.kp == derived["pid"]["kp"]
    assert pinned["controller"] == {"gain_set": "tuned", "pid_gain_set": "robust"}
    text = tuned_spec_toml("stage.toml", [{"law": "smc", "start_cost": 2.0, "cost": 1.0, "worst": 1.5, "evaluations": 1,
                                          "budget": 1, "runs": 1, "refused": 0, "cost_definition": "J",
                                          "at_bounds": {}, "values": {"tuned.gamma_N": 0.5},
                                          "pinned": {"controller": {"gain_set": "tuned"},
                                                     "impedance": pinned["impedance"]}}])
    (tmp_path / "tuned.toml").write_text(text)
    tuned = load_spec(tmp_path / "tuned.toml")
    assert tuned.controller.gain_set == "tuned" and tuned.tuned.gamma_N == 0.5
    assert tuned.impedance.mass_kg == pytest.approx(0.05, rel=1e-5)
