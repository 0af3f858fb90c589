"""Uniform converters (DAC, ADCs) between a physical value (SI) and codes.

Codes are unsigned, offset binary: code c stands for `low + c * lsb` with
`lsb = (high - low) / 2**bits`, so code 0 is exactly `low` and the top code is one LSB below
`high`. Conversions round to the nearest code (ties upward) and saturate outside the range.
The plant's signal chain and the FMU's physical-unit interface both use them.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Converter:
    """A uniform converter between a physical value (SI) and codes 0 .. 2**bits - 1."""

    bits: int
    low: float
    high: float

    @property
    def lsb(self) -> float:
        """Value of one code step, (high - low) / 2**bits (SI unit of the value)."""
        return (self.high - self.low) / 2**self.bits

    @property
    def max_code(self) -> int:
        """Top code, 2**bits - 1."""
        return 2**self.bits - 1

    def to_code(self, value):
        """Nearest code to `value`, saturated to the code range (works on arrays).

        Parameters
        ----------
        value : float or array_like
            Physical value (SI unit of the converter: V, m or N).

        Returns
        -------
        int or numpy.ndarray of int64
            Code(s) in 0 .. max_code; an int for a scalar.
        """
        code = np.floor((np.asarray(value, dtype=float) - self.low) / self.lsb + 0.5)
        code = np.clip(code, 0, self.max_code)
        return code.astype(np.int64) if np.ndim(code) else int(code)

    def code_of(self, value: float) -> int:
        """Scalar `to_code` without numpy, for the per-sample loop.

        Parameters
        ----------
        value : float
            Physical value (SI unit of the converter: V, m or N).

        Returns
        -------
        int
            Code in 0 .. max_code.
        """
        code = math.floor((value - self.low) / self.lsb + 0.5)
        return 0 if code < 0 else self.max_code if code > self.max_code else code

    def to_value(self, code):
        """Value that a code stands for; codes outside the range saturate.

        Parameters
        ----------
        code : int or array_like of int
            Code(s); outside 0 .. max_code they are clamped first.

        Returns
        -------
        float or numpy.ndarray
            Value(s) low + code * lsb (SI unit of the converter); a float for a scalar.
        """
        code = np.clip(np.asarray(code, dtype=np.int64), 0, self.max_code)
        value = self.low + code * self.lsb
        return value if np.ndim(value) else float(value)
