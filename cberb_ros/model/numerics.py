"""Tolerances of the decisions the model takes on float64 results.

A boundary compares a computed quantity with a limit: a split with the zero-rate split, a
detuning with zero, a voltage with pull-in, a frequency with another. The computed side
carries round-off that differs in its last bits from one BLAS kernel, SIMD level or CPU
to another (the Gauss quadratures are BLAS dot products, the uncoupled frequencies LAPACK
eigenvalues). Each decision here uses an explicit tolerance, a stated number of float64
units of the quantity compared, so that no decision hangs on the last bit.

Measured spread: re-simulating a bag written on another x86-64 CPU reproduces its
frequencies to 7 ulp (1.5e-15 relative); ``COEFFICIENT_ULPS`` is 256, a margin of 30.
"""

from __future__ import annotations

import math
from typing import Any

__all__ = [
    "COEFFICIENT_ULPS",
    "PAIR_ULPS",
    "coefficient_resolution",
    "pair_resolution",
]

EPS = 2.0**-52
# Round-off of a quantity computed from the device (coefficients, frequencies, voltages):
# the cross-kernel spread of such results with a margin, in units of the float64 epsilon.
COEFFICIENT_ULPS = 256
# Round-off of a frequency pair given in float64 Hz: each of lower_hz and upper_hz is
# rounded once (the model's own pair at rest sits within 1.87 ulp of upper_hz of the
# zero-rate split over 300 devices drawn within +-25 % in E, L, a, b at biases 0-20 V);
# 3 ulp of upper_hz. No wider: a mismatched device reads 0 below the rate whose split
# change is this band, and at 4 ulp that would exceed the estimate's backward error of
# 8 ulp times the noise gain (test_property_inputs).
PAIR_ULPS = 3


def coefficient_resolution(*terms: Any) -> Any:
    """Absolute round-off of a difference or sum of these computed terms: 256 eps of their size.

    Floats give a float; arrays (a coefficient set over many samples) an array.
    """
    total: Any = 0.0
    for t in terms:
        total = total + abs(t)
    return COEFFICIENT_ULPS * EPS * total


def pair_resolution(upper_hz: float) -> float:
    """Round-off of a split given as two float64 frequencies, Hz: 3 ulp of ``upper_hz``."""
    return PAIR_ULPS * math.ulp(abs(upper_hz))
