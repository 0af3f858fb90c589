"""Robust tuning: the default PID's margins, the seeded ensemble, the ensemble cost, the equal
budget, and the gain sets (robust by default, today's PID kept as pid-nominal)."""
import numpy as np
import pytest

from design.margins import MIN_GAIN_MARGIN_DB, MIN_PHASE_MARGIN_DEG
from design.pi_model import PIModel
from design.pipeline import build_design
from design.spec import PID_GAIN_SETS, load_spec
from design.typed import PID_GAIN_SETS as TYPED_PID_GAIN_SETS
from design.uncertainty import mode_grid
from sim.experiments.campaign_file import load_campaign
from sim.loop import ensemble, tuning
from sim.loop.ensemble import TUNING_ENSEMBLE, draw_ensemble, ensemble_scenarios, linear_stages
from sim.loop.tuning import ensemble_cost, nominal_pid_margins, tune_both
from sim.plant.scenario import load_scenario

# The PID tuned on the nominal plant alone (default.toml before ensemble tuning).
TODAYS_PID = {"kp": 1.45623, "ki_per_s": 967.762, "kd_s": 1.53241e-06, "derivative_filter_Hz": 506.047}


def test_the_default_pid_meets_the_margins_on_the_nominal_loop():
    spec = load_spec("default")
    assert spec.controller.pid_gain_set == "robust"
    for delay, m in nominal_pid_margins(spec).items():
        assert m.closed_loop_stable, delay
        assert m.phase_margin_deg >= MIN_PHASE_MARGIN_DEG and m.gain_margin_dB >= MIN_GAIN_MARGIN_DB, (delay, m)
    assert tuning.margin_shortfall(nominal_pid_margins(spec)) == 0.0


def test_the_default_pid_keeps_its_margins_on_every_ensemble_plant():
    spec = load_spec("default")
    stages = [stage for _, sc in ensemble_scenarios() for stage in linear_stages(sc).values()]
    assert len(stages) == 17  # the nominal plant in free motion, each member free and in contact
    for m in tuning.member_pid_margins(spec, stages):
        assert m.closed_loop_stable
        assert m.phase_margin_deg >= tuning.MEMBER_MIN_PHASE_MARGIN_DEG and m.gain_margin_dB >= tuning.MEMBER_MIN_GAIN_MARGIN_DB
    assert tuning.pid_shortfall(spec, stages) == (0.0, 0.0)
    # today's PID: the nominal loop misses the requirement, and most plants' loops are unstable
    nominal, plants = tuning.pid_shortfall(spec.replace(controller={"pid_gain_set": "nominal"}), stages)
    assert nominal > 0 and plants > 1


def test_the_default_pid_keeps_its_margins_at_the_effects_corners():
    """The constraint's corners (a sample of DAC delay, amplifier 1 or 10 kHz, the second mode
    1.5-4 kHz at gain 0.05 and damping 0.01) on every ensemble plant: the default PID is stable
    with >= 30 deg / 6 dB on each, the robust PID of before (kd 1.67e-3 s) is not."""
    spec = load_spec("default")
    stages = tuning.pid_constraint_stages(ensemble_scenarios())
    assert sum(s.has_effects for s in stages) == 2 * 17 + len(mode_grid(spec.uncertainty))
    assert tuning.pid_shortfall(spec, stages) == (0.0, 0.0)
    before = spec.replace(pid={"kp": 1.67536, "ki_per_s": 117.965, "kd_s": 0.00166837, "derivative_filter_Hz": 478.689})
    assert tuning.pid_shortfall(before, stages)[1] > 1.0


def test_the_effects_corners_are_the_declared_uncertaintys():
    """The corners come from the spec's [uncertainty] (whose defaults cover the robustness
    campaign: tests/test_certify.py): narrowing it changes them."""
    stage = ensemble.linear_stages(load_scenario("tuning"))["free"]
    u = load_spec("default").uncertainty
    corners = ensemble.effect_corners(stage, with_mode=True, uncertainty=u)
    assert {c.dac_delay_samples for c in corners} == {u.dac_delay_samples[1]}
    assert {c.amplifier_bandwidth_Hz for c in corners[:2]} == set(u.amplifier_bandwidth_Hz)
    assert [c.mode_frequency_Hz for c in corners[2:]] == mode_grid(u)
    assert {(c.mode_gain, c.mode_damping) for c in corners[2:]} == {(u.mode_gain_max, u.mode_damping_min)}
    narrow = load_spec("default").replace(uncertainty={"dac_delay_samples": (0.0, 0.5), "mode_gain_max": 0.0}).uncertainty
    assert [c.dac_delay_samples for c in ensemble.effect_corners(stage, with_mode=True, uncertainty=narrow)] == [0.5, 0.5]


def test_the_ensemble_is_the_seeded_draw_and_reviewable():
    assert list(TUNING_ENSEMBLE) == draw_ensemble()
    scenarios = ensemble_scenarios()
    assert [n for n, _ in scenarios] == ["nominal"] + [f"member {i}" for i in range(1, 9)]
    nominal = load_scenario("tuning")
    for override in TUNING_ENSEMBLE:  # inside the ranges the module states
        assert 0.7 <= override["stage"]["mass_kg"] / nominal.stage.mass_kg <= 1.3
        assert 0.1 <= override["stage"]["damping_Ns_per_m"] / nominal.stage.damping_Ns_per_m <= 2.0
        assert 0.8 <= override["stage"]["stiffness_N_per_m"] / nominal.stage.stiffness_N_per_m <= 1.2
        assert 0.8 <= override["hysteresis"]["stroke_um"] / nominal.hysteresis.stroke_um <= 1.2
        assert 0.7 <= override["hysteresis"]["loop_width_pct"] / nominal.hysteresis.loop_width_pct <= 1.3
        assert 0.3 <= override["load"]["stiffness_N_per_m"] / nominal.load.stiffness_N_per_m <= 3.0
        assert all(26.0 <= t <= 60.0 for t in override["temperature"]["values_C"])


# A linear "PI model" (0.25 um/V, no hysteresis): enough to build a design without identifying one.
LINEAR_MODEL = PIModel(r=[0.0], w=[1.0], d=[0.0], s=[1.0], input_scale=100.0, output_scale=25e-6)


def _short(scenarios, seconds=0.7):
    return [(name, sc.replace(run={"duration_s": seconds})) for name, sc in scenarios]


def test_the_ensemble_cost_is_the_same_number_for_the_same_inputs():
    spec = load_spec("default")
    scenarios = _short(ensemble_scenarios()[:3])
    for law in ("smc", "pid"):
        first = ensemble_cost(spec, LINEAR_MODEL, law, scenarios)
        again = ensemble_cost(spec, LINEAR_MODEL, law, _short(ensemble_scenarios()[:3]))
        assert first == again
        assert first["cost"] == pytest.approx(np.mean(list(first["members"].values())), rel=1e-12)
        assert list(first["members"]) == ["nominal", "member 1", "member 2"]


def test_both_laws_get_the_same_budget(monkeypatch):
    calls = {"smc": 0, "pid": 0}

    def fake_cost(spec, pi_model, law, scenarios):
        calls[law] += 1
        theta = np.log([spec.tuned.lambda_Ns_per_m, spec.tuned.gamma_N, spec.pid.kp, spec.pid.ki_per_s])
        j = float(np.sum((theta - 1.0) ** 2))
        return {"cost": j, "worst": j, "members": {"nominal": j}, "invalid": 0}

    monkeypatch.setattr(tuning, "ensemble_cost", fake_cost)
    budget = 9
    results = tune_both(load_spec("nominal"), None, budget, ensemble=True, log=lambda line: None)
    assert [r["law"] for r in results] == ["smc", "pid"]
    for r in results:
        assert r["budget"] == budget and r["evaluations"] == budget  # 9 calls do not finish a Powell sweep
        assert r["runs"] + r["refused"] == budget
        assert len(r["scenarios"]) == 9
    assert calls["smc"] == results[0]["runs"] and calls["pid"] == results[1]["runs"]


def test_the_pid_nominal_gain_set_builds_todays_pid():
    assert PID_GAIN_SETS == TYPED_PID_GAIN_SETS == ("robust", "nominal", "stage")
    default = load_spec("default")
    nominal = default.replace(controller={"pid_gain_set": "nominal"})
    design = build_design(nominal, LINEAR_MODEL, fixed_point=False)
    assert design.pid.to_dict() == {"gain_set": "nominal", **TODAYS_PID}
    # the spec kept for comparison builds the same PID, and the default one builds the robust set
    assert build_design(load_spec("nominal"), LINEAR_MODEL, fixed_point=False).pid == design.pid
    robust = build_design(default, LINEAR_MODEL, fixed_point=False).pid
    assert robust.gain_set == "robust" and robust.kp != TODAYS_PID["kp"]
