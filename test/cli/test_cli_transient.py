"""``cberb transient``: JSON keys, decimation, one-line errors."""

from __future__ import annotations

import json

import pytest

from cberb_ros.cli import main


def test_transient_json(capsys: pytest.CaptureFixture[str]) -> None:
    small = ["--amplitude-sense-m", "2e-10", "--amplitude-drive-m", "2e-10"]
    argv = ["transient", "--omega", "100", "--duration", "0.02", "--mode-match", "--json"]
    rc = main([*argv, "--quiet", *small])
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    for key in ("time_s", "lower_hz", "upper_hz", "rate_estimate_rad_s", "quasi_static_lower_hz",
                "quasi_static_upper_hz", "rate_applied_rad_s", "steps", "wall_s"):  # fmt: skip
        assert key in out
    assert 0 < len(out["time_s"]) <= 10_000
    assert out["rate_estimate_rad_s"][-1] == pytest.approx(100.0, rel=1e-2)


@pytest.mark.parametrize(
    "argv",
    [
        ["transient", "--duration", "0.1"],
        ["transient", "--omega", "1", "--omega-profile", "sine", "--duration", "0.1"],
        ["transient", "--omega", "1", "--duration", "-1"],
        ["transient", "--omega", "1", "--duration", "0.1", "--amplitude-sense-m", "1e-6"],
        ["transient", "--omega", "1", "--duration", "0.1", "--set", "quality_factor=-3"],
    ],
)
def test_transient_bad_input_is_one_line_exit_2(
    argv: list[str], capsys: pytest.CaptureFixture[str]
) -> None:
    try:
        rc = main([*argv, "--quiet"])
    except SystemExit as exc:
        rc = int(exc.code or 0)
    assert rc == 2
    err = capsys.readouterr().err.strip()
    assert err and len(err.splitlines()) == 1
