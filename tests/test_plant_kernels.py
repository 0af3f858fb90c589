"""The plant kernels' speed-ups of issue 27 against independent routes: the allocation-free
interpolation against NumPy's, the borrowed views against the arrays they view, the nominal
sample's precomputed transition against scipy's matrix exponential, and the nominal kernel's
energy bound (which skips the extremum search) against the densely sampled exact solution."""
import math

import numpy as np
import pytest
from numba import njit
from scipy.linalg import expm

from sim.plant.borrowed import borrowed
from sim.plant.layout import P_B, P_BC, P_H, P_K, P_KC, P_M, interp_at
from sim.plant.model import Plant, _segment, _stays_on_its_side, sample_transitions
from tests.test_plant_effects import BASE


@njit
def _interp_both(xs, xp, fp, out):
    for i in range(xs.shape[0]):
        out[i, 0] = interp_at(xs[i], xp, fp)
        out[i, 1] = np.interp(xs[i], xp, fp)


def test_interp_at_is_numpys_interp_to_the_bit():
    """Inside, outside, on the nodes and at both ends, and with a NaN: NumPy's np.interp and
    numba's, bit for bit (the plant's temperature tables are increasing grids)."""
    rng = np.random.default_rng(27)
    xp = np.linspace(15.0, 70.0, 23)
    fp = rng.normal(size=xp.size) * 1e-6
    xs = np.concatenate([rng.uniform(10.0, 75.0, 5000), xp, [xp[0], xp[-1], 14.999, 70.001, np.nan]])
    out = np.empty((xs.size, 2))
    _interp_both(xs, xp, fp, out)
    want = np.interp(xs, xp, fp)
    assert np.array_equal(out[:, 0], want, equal_nan=True)
    assert np.array_equal(out[:, 0], out[:, 1], equal_nan=True)
    assert interp_at(3.0, np.array([1.0]), np.array([4.0])) == 4.0


@njit
def _write_through(a):
    view = borrowed(a)
    for i in range(view.shape[0]):
        for j in range(view.shape[1]):
            view[i, j] = 10 * i + j
    return view.shape[0], view.shape[1], view.strides[0], view.strides[1]


def test_a_borrowed_view_is_the_array_itself():
    """Writes through a borrowed view of a strided slice land in the array, shape and strides kept."""
    base = np.zeros((6, 8))
    part = base[1:5, ::2]
    shape0, shape1, s0, s1 = _write_through(part)
    assert (shape0, shape1, s0, s1) == (*part.shape, *part.strides)
    assert np.array_equal(part, 10 * np.arange(4)[:, None] + np.arange(4)[None, :])
    assert np.count_nonzero(base) == 15  # only the viewed elements (the first, 0, stays 0)


def test_the_nominal_samples_transition_is_the_matrix_exponential():
    """sample_transitions' rows against scipy's expm of [[0, 1], [-k/m, -b/m]] h, free and in
    contact, and the creep decays against e^(-h/tau)."""
    plant = Plant(BASE)
    prm, tau = plant.params, plant.tau
    pre = sample_transitions(prm, tau)
    for contact in (0, 1):
        b = prm[P_B] + (prm[P_BC] if contact else 0.0)
        k = prm[P_K] + (prm[P_KC] if contact else 0.0)
        want = expm(np.array([[0.0, 1.0], [-k / prm[P_M], -b / prm[P_M]]]) * prm[P_H])
        assert np.allclose(pre[contact, :4], want.ravel(), rtol=1e-12, atol=1e-15)
        assert np.allclose(pre[contact, 4:4 + tau.size], np.exp(-prm[P_H] / tau), rtol=1e-14, atol=0.0)


def _crosses(x0, v0, z0, hx, cw, tau, force0, k_act, m, b, k, h, gap, inside):
    """Whether the exact solution, sampled at 2000 points over the sample, leaves its side of the gap."""
    pre = np.zeros((3, 4 + 2 * tau.size))
    xs = [_segment(x0, v0, z0, hx, cw, tau, force0, k_act, m, b, k, t, pre)[0] for t in np.linspace(0.0, h, 2000)]
    return (min(xs) <= gap) if inside else (max(xs) >= gap)


@pytest.mark.parametrize("inside", [False, True])
def test_the_nominal_energy_bound_never_hides_a_crossing(inside):
    """Random states near the gap, free and in contact, light and heavy damping: whenever the bound
    says the stage stays on its side, the densely sampled exact solution does; and it is not
    vacuous (it clears most states well away from the gap)."""
    rng = np.random.default_rng(14 + inside)
    plant = Plant(BASE)
    prm, tau = plant.params, plant.tau
    m, k_act, h, gap = prm[P_M], prm[P_K], prm[P_H], 16e-6
    cleared = 0
    for _ in range(300):
        b = prm[P_B] * math.exp(rng.uniform(math.log(0.05), math.log(3.0))) + (prm[P_BC] if inside else 0.0)
        k = k_act + (prm[P_KC] if inside else 0.0)
        x0 = gap + (1 if inside else -1) * math.exp(rng.uniform(math.log(0.02e-6), math.log(3e-6)))
        v0 = rng.normal(0.0, 1e-3)
        hx = rng.uniform(0, 15e-6)
        z0, cw = hx + rng.normal(0.0, 0.2e-6, tau.size), np.full(tau.size, 0.02)
        force0 = k * (x0 + rng.normal(0.0, 0.3e-6))  # an equilibrium near the start
        row = sample_transitions(prm, tau)[1 if inside else 0]
        row[4 + tau.size:] = m / tau ** 2 - b / tau + k  # the denominators at this b and k
        if _stays_on_its_side(x0, v0, z0, hx, cw, tau, force0, k_act, m, k, row, gap, inside):
            cleared += 1
            assert not _crosses(x0, v0, z0, hx, cw, tau, force0, k_act, m, b, k, h, gap, inside)
    assert cleared >= 30


def test_the_nominal_energy_bound_counts_the_velocity():
    """A stage below the gap, its particular solution well below too, moving fast towards it: it
    crosses within the sample, and the bound (the free response's energy) says it may."""
    plant = Plant(BASE)
    prm, tau = plant.params, plant.tau
    m, k_act, h, gap = prm[P_M], prm[P_K], prm[P_H], 16e-6
    x0, v0 = gap - 0.2e-6, 5e-3  # 0.5 um per sample towards the gap
    z0, cw, hx = np.zeros(tau.size), np.zeros(tau.size), 0.0
    force0 = k_act * (gap - 1e-6)  # equilibrium 1 um below the gap
    row = sample_transitions(prm, tau)[0]
    assert _crosses(x0, v0, z0, hx, cw, tau, force0, k_act, m, prm[P_B], k_act, h, gap, False)
    assert not _stays_on_its_side(x0, v0, z0, hx, cw, tau, force0, k_act, m, k_act, row, gap, False)
