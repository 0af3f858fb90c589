"""The signal chain: DAC -> amplifier -> stage -> sensors -> ADCs (converters in design/converters.py)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from design.converters import Converter


@dataclass(frozen=True)
class Amplifier:
    gain: float
    low: float
    high: float

    def volts(self, volts_in: float) -> float:
        """Scalar output voltage, without numpy."""
        return min(max(volts_in * self.gain, self.low), self.high)

    def __call__(self, volts_in):
        out = np.clip(np.asarray(volts_in, dtype=float) * self.gain, self.low, self.high)
        return out if np.ndim(out) else float(out)


def converters(chain):
    """(dac, amplifier, position_adc, force_adc) from a scenario's [signal_chain], in SI units."""
    return (
        Converter(chain.dac_bits, chain.dac_min_V, chain.dac_max_V),
        Amplifier(chain.amplifier_gain, chain.amplifier_min_V, chain.amplifier_max_V),
        Converter(chain.position_adc_bits, chain.position_min_um * 1e-6, chain.position_max_um * 1e-6),
        Converter(chain.force_adc_bits, chain.force_min_N, chain.force_max_N),
    )
