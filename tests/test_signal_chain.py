"""DAC and ADC codes are exact at the range edges and saturate outside."""
import numpy as np
import pytest

from design.converters import Converter
from sim.plant.signal_chain import Amplifier


@pytest.mark.parametrize("bits,low,high", [(16, -10.0, 10.0), (16, -10e-6, 40e-6), (12, 0.0, 5.0)])
def test_codes_at_edges_and_outside(bits, low, high):
    conv = Converter(bits, low, high)
    top = 2**bits - 1
    lsb = (high - low) / 2**bits
    assert conv.to_code(low) == 0
    assert conv.to_code(low + top * lsb) == top
    assert conv.to_code(low - 1000 * lsb) == 0
    assert conv.to_code(high) == top and conv.to_code(high + 5.0) == top
    assert conv.to_value(0) == low
    assert conv.to_value(top) == pytest.approx(high - lsb, abs=1e-12 * abs(high - low))
    assert conv.to_value(-5) == low and conv.to_value(top + 7) == conv.to_value(top)
    # Round to nearest: a value just under half an LSB above a code stays on it.
    assert conv.to_code(low + 10 * lsb + 0.49 * lsb) == 10
    assert conv.to_code(low + 10 * lsb + 0.51 * lsb) == 11


def test_round_trip_of_every_code():
    conv = Converter(16, -10.0, 10.0)
    codes = np.arange(2**16)
    assert np.array_equal(conv.to_code(conv.to_value(codes)), codes)


def test_amplifier_saturates():
    amp = Amplifier(10.0, -20.0, 120.0)
    assert amp(5.0) == 50.0
    assert amp(-3.0) == -20.0
    assert amp(13.0) == 120.0
    assert np.array_equal(amp(np.array([-10.0, 0.0, 10.0])), [-20.0, 0.0, 100.0])


def test_scalar_paths_equal_array_paths():
    conv = Converter(16, -10e-6, 40e-6)
    values = np.linspace(-12e-6, 42e-6, 5001)
    assert [conv.code_of(v) for v in values] == list(conv.to_code(values))
    amp = Amplifier(10.0, -20.0, 120.0)
    assert [amp.volts(v) for v in (-3.0, 0.5, 13.0)] == list(amp(np.array([-3.0, 0.5, 13.0])))
