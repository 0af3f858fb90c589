"""Cost per step over a campaign's runs (issue 27, step 3): the slowest run against the median."""
from sim.experiments.campaign import cost_per_step, steps_per_cpu_s
from sim.experiments.campaign_bench import without_effects
from sim.experiments.campaign_file import draw_scenario, load_campaign
from sim.plant.model import effects_on


def rows(cpu_per_run):
    return [{"draw": i, "controller": "smc-fixed", "steps": 1000, "cpu_s": c} for i, c in enumerate(cpu_per_run)]


def test_a_slow_outlier_shows_as_max_over_median():
    even = cost_per_step(rows([0.010, 0.011, 0.009, 0.010, 0.010]))
    assert even["max_over_median"] == 1.1 and even["median_us_per_step"] == 10.0
    seeded = cost_per_step(rows([0.010, 0.011, 0.009, 0.010, 0.050]))  # one run five times as slow per step
    assert seeded["max_over_median"] == 5.0 and seeded["slowest"] == {"draw": 4, "controller": "smc-fixed"}


def test_a_failed_run_has_no_speed_and_is_left_out():
    failed = {"draw": 9, "controller": "pid-fixed", "steps": None, "cpu_s": 0.2}
    assert steps_per_cpu_s(failed) is None
    assert cost_per_step(rows([0.010, 0.020]) + [failed])["runs"] == 2


def test_the_benchs_nominal_draws_run_the_nominal_kernel():
    """make bench compares the effects kernel with the nominal one on the same draws: every effect
    the default campaign draws (the moving load and P(t) among them) must be off in the nominal ones."""
    campaign = load_campaign("robustness")
    draws = [draw_scenario(campaign, i, 1.0) for i in range(24)]
    assert sum(effects_on(s) for s in draws) == 24
    assert not any(effects_on(without_effects(s)) for s in draws)
