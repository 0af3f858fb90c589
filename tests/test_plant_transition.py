"""The effects plant's precomputed transition (issue 27): it is taken, it agrees with the general
path to rounding, and the contact bound that lets it skip the contact search is what keeps the
contacts: a bound that is too tight (seeded) misses them against solve_ivp."""
import numpy as np

from sim.plant.model import Plant
from tests.test_plant_effects import BASE, drive, ivp_of, worst

# A campaign draw's effects: fractional DAC delay, lagging amplifier, second mode; through contact.
EFFECTS = BASE.replace(signal_chain={"dac_delay_samples": 0.37, "amplifier_bandwidth_Hz": 3000.0},
                       second_mode={"modal_gain": 0.03, "frequency_Hz": 2500.0, "damping_ratio": 0.02},
                       stage={"damping_Ns_per_m": 150.0})  # rings: overshoots into the gap
BOUND_WEIGHTS = 11  # index of the contact bound's real weights in Plant._modal


def run_with_bound(scale):
    """A run of EFFECTS with the contact bound's weights scaled (1: as built; inf: never skips)."""
    plant = Plant(EFFECTS)
    modal = list(plant._modal)
    modal[BOUND_WEIGHTS] = np.where(modal[BOUND_WEIGHTS] > 0, modal[BOUND_WEIGHTS] * scale, 0.0)
    plant._modal = tuple(modal)
    volts = drive(np.arange(EFFECTS.steps) * EFFECTS.run.sample_time_s)
    return plant, volts, plant.run_voltages(volts)


def test_the_precomputed_transition_is_taken_and_agrees_with_the_general_path():
    """With the bound at infinity every piece goes the general (modal, contact-searching) way;
    as built, most skip it: the positions differ in their last bits only, the contacts not at all."""
    _, _, fast = run_with_bound(1.0)
    _, _, general = run_with_bound(np.inf)
    assert np.count_nonzero(np.diff((fast["contact_force"] > 0).astype(int))) >= 3
    assert not np.array_equal(fast["position"], general["position"])  # the fast path ran
    assert np.max(np.abs(fast["position"] - general["position"])) <= 1e-18
    assert np.array_equal(fast["contact_force"] > 0, general["contact_force"] > 0)


def test_a_contact_bound_too_tight_misses_contacts_against_solve_ivp():
    """The bound as built keeps the amplifier-lag tolerance against solve_ivp (1e-13 m, as in
    tests/test_plant_effects.py); with its weights at zero it trusts the equilibrium alone, and
    the ringing stage's overshoots into the gap go unseen: errors of tens of nanometres."""
    plant, volts, record = run_with_bound(1.0)
    ivp = ivp_of(EFFECTS, plant, volts, record)
    assert worst(ivp, record) <= 1e-13
    _, _, blind = run_with_bound(0.0)
    assert worst(ivp, blind) > 1e-9
