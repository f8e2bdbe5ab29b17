"""Property-based tests: random input never escapes as an exception, never yields NaN.

Every refusal is a CberbError (a ValueError) whose message names what is wrong.
"""

from __future__ import annotations

import contextlib
import io
import json
import math

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cberb_ros.cli import main
from cberb_ros.model import (
    CberbError,
    DeviceParameters,
    OperatingPoint,
    coupled_frequencies,
    invert_rate,
    invert_rate_unchecked,
    mode_matched_point,
    whirl_sign,
)
from cberb_ros.model.parameters import PARAMETER_UNITS

MATCHED = mode_matched_point(DeviceParameters(), vdc_sense=0.0)
MISMATCHED = OperatingPoint(DeviceParameters(), 0.0, 0.0)

numbers = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-(10**30), max_value=10**30),
)
texty = st.one_of(
    numbers.map(repr),
    st.text(min_size=0, max_size=12),
    st.sampled_from(["nan", "inf", "-inf", "1e400", "", " ", "0x10", "1,5", "--json"]),
)


def run_cli(argv: list[str]) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(argv)
        except SystemExit as exc:  # argparse's own exits (--help is not generated here)
            code = int(exc.code or 0)
    return code, out.getvalue(), err.getvalue()


def assert_clean_outcome(code: int, out: str, err: str) -> None:
    assert "Traceback" not in err
    if code == 0:
        # Valid input: one JSON object with finite numbers only (json refuses NaN on dump).
        payload = json.loads(out)
        assert isinstance(payload, dict)
    else:
        assert code == 2, (code, err)
        lines = err.strip().splitlines()
        assert len(lines) == 1 and "error" in lines[0], err
        assert out == ""


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    cmd=st.sampled_from(["modes", "pull-in", "match", "stability"]),
    flag=st.sampled_from(["--vdc-drive", "--vdc-sense", "--set"]),
    value=texty,
    name=st.sampled_from([*PARAMETER_UNITS, "bogus", ""]),
)
def test_cli_parser_never_escapes(cmd: str, flag: str, value: str, name: str) -> None:
    if flag == "--set":
        argv = [cmd, "--json", "--set", f"{name}={value}"]
    elif cmd in ("pull-in",):
        argv = [cmd, "--json", "--set", f"youngs_modulus={value}"]
    else:
        argv = [cmd, "--json", flag, value]
    assert_clean_outcome(*run_cli(argv))


@settings(max_examples=400, deadline=None)
@given(lower=texty, upper=texty, whirl=st.sampled_from(["1", "-1", "0", "2", "x"]))
def test_cli_invert_never_escapes(lower: str, upper: str, whirl: str) -> None:
    code, out, err = run_cli(
        ["invert", "--json", "--lower-hz", lower, "--upper-hz", upper, "--whirl", whirl]
    )
    assert_clean_outcome(code, out, err)
    if code == 0:
        assert math.isfinite(json.loads(out)["omega_rad_s"])


@settings(max_examples=300, deadline=None)
@given(omegas=st.lists(numbers.map(float), min_size=1, max_size=4))
def test_cli_frequencies_never_escapes(omegas: list[float]) -> None:
    argv = ["frequencies", "--json", "--omega", *[repr(w) for w in omegas]]
    code, out, err = run_cli(argv)
    assert_clean_outcome(code, out, err)
    if code == 0:
        data = json.loads(out)
        assert all(math.isfinite(f) and f > 0 for f in data["lower_hz"] + data["upper_hz"])


@settings(max_examples=500, deadline=None)
@given(
    overrides=st.dictionaries(
        st.sampled_from([*PARAMETER_UNITS, "unknown_field"]), numbers, max_size=3
    )
)
def test_device_parameters_refuse_with_reason(overrides: dict) -> None:
    try:
        device = DeviceParameters().with_overrides(overrides)
    except CberbError as exc:
        assert isinstance(exc, ValueError)
        message = str(exc)
        assert message and any(name in message for name in overrides), message
        return
    for value in device.as_dict().values():
        assert math.isfinite(value) and value > 0


@settings(max_examples=1000, deadline=None)
@given(
    lower=st.floats(allow_nan=True, allow_infinity=True),
    upper=st.floats(allow_nan=True, allow_infinity=True),
    whirl=st.sampled_from([1, -1, 0]),
    matched=st.booleans(),
)
def test_inversion_never_nan(lower: float, upper: float, whirl: int, matched: bool) -> None:
    op = MATCHED if matched else MISMATCHED
    rate, valid = invert_rate_unchecked(op, lower, upper, whirl)
    assert np.isfinite(rate).all()
    try:
        value = invert_rate(op, lower, upper, whirl)
    except CberbError as exc:
        assert not valid.all()
        assert "Hz" in str(exc) or "whirl" in str(exc)
        return
    assert valid.all() and np.isfinite(value).all()


@settings(max_examples=500, deadline=None)
@given(
    omega=st.floats(min_value=-3e4, max_value=3e4, allow_nan=False),
    matched=st.booleans(),
)
def test_inversion_round_trip_random_rates(omega: float, matched: bool) -> None:
    op = MATCHED if matched else MISMATCHED
    sweep = coupled_frequencies(op, omega)
    rate = float(invert_rate(op, sweep.lower_hz, sweep.upper_hz, whirl_sign(op, omega)))
    assert math.isfinite(rate)
    # Backward stable: error within a few ulp of frequency times the local noise gain.
    from cberb_ros.model import rate_noise_gain_rad_s_per_hz

    gain = float(rate_noise_gain_rad_s_per_hz(op, omega)) if omega != 0 else math.inf
    bound = 8 * float(np.spacing(sweep.upper_hz)) * gain
    assert abs(rate - omega) <= max(bound, 1e-9 * abs(omega)) or abs(omega) < 1e-6
