"""Built-in rate profiles."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from cberb_ros.model import ParameterError
from cberb_ros.sensor import PROFILE_KINDS, RateProfile

T = np.linspace(-3.0, 25.0, 2801)


@pytest.mark.parametrize("kind", PROFILE_KINDS)
def test_scalar_and_vector_agree(kind: str) -> None:
    p = RateProfile(kind, amplitude_rad_s=2.0, period_s=4.0, offset_rad_s=0.5)
    assert_allclose(p(T), [p.at(float(t)) for t in T], rtol=0, atol=1e-12)


def test_shapes() -> None:
    t = np.array([0.0, 1.0, 2.0, 3.0])
    assert_allclose(RateProfile("none", 2.0, 4.0, 1.0)(t), 0.0)
    assert_allclose(RateProfile("constant", 2.0, 4.0, 1.0)(t), 3.0)
    assert_allclose(RateProfile("step", 2.0, 4.0, 1.0)(t), [1.0, 1.0, 3.0, 3.0])
    assert_allclose(RateProfile("sine", 2.0, 4.0, 1.0)(t), [1.0, 3.0, 1.0, -1.0], atol=1e-12)
    assert_allclose(RateProfile("ramp", 2.0, 4.0, 1.0)(t), [1.0, 1.5, 2.0, 2.5])


def test_periodic() -> None:
    for kind in ("step", "sine", "ramp"):
        p = RateProfile(kind, 1.0, 2.5)
        assert_allclose(p(T), p(T + 2.5), atol=1e-9)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"kind": "square"}, "profile='square'"),
        ({"kind": "sine", "period_s": 0.0}, "profile_period=0"),
        ({"kind": "sine", "amplitude_rad_s": math.inf}, "profile_amplitude"),
    ],
)
def test_validation(kwargs: dict[str, object], match: str) -> None:
    with pytest.raises(ParameterError, match=match):
        RateProfile(**kwargs)  # type: ignore[arg-type]
