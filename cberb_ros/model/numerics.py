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
# rounded once (the model's own pair at rest sits within 1.03 ulp of upper_hz of the
# zero-rate split, at every bias of the default device); 8 ulp of upper_hz.
PAIR_ULPS = 8


def coefficient_resolution(*terms: Any) -> Any:
    """Absolute round-off of a difference or sum of these computed terms: 256 eps of their size.

    Floats give a float; arrays (a coefficient set over many samples) an array.
    """
    total: Any = 0.0
    for t in terms:
        total = total + abs(t)
    return COEFFICIENT_ULPS * EPS * total


def pair_resolution(upper_hz: float) -> float:
    """Round-off of a split given as two float64 frequencies, Hz: 8 ulp of ``upper_hz``."""
    return PAIR_ULPS * math.ulp(abs(upper_hz))
