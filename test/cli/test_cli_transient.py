"""``cberb transient``: JSON keys, decimation, one-line errors."""

from __future__ import annotations

import json
from pathlib import Path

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
        ["transient", "--omega", "1"],
        ["transient", "--omega", "0", "--plot-amplitude", "a.png"],
        ["transient", "--thermal", "--plot-amplitude", "a.png"],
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


def test_transient_amplitude_sweep(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    png = tmp_path / "amplitude.png"
    # 10 ms read per amplitude after the 50 ms lock-in: enough without noise.
    fast = ["--duration", "0.06", "--steps-per-period", "50"]
    rc = main(
        ["transient", "--plot-amplitude", str(png), *fast, "--json", "--quiet", "--mode-match"]
    )
    assert rc == 0
    assert png.stat().st_size > 10_000
    out = json.loads(capsys.readouterr().out)
    amps = out["amplitude_m"]
    assert len(amps) == 16 and amps[-1] == pytest.approx(0.4e-6)
    k = amps.index(pytest.approx(0.2e-6))
    for name in ("sense", "drive", "detuning"):
        key = f"{name}_hz" if name == "detuning" else f"{name}_shift_hz"
        averaging = out[key.replace("_hz", "_averaging_hz")]
        assert out[key][k] == pytest.approx(averaging[k], rel=0.03)
    # Matched at vanishing amplitude, detuned by the softening at 0.2 um, and the trim.
    assert abs(out["split_hz"][0]) < 0.1 and out["split_hz"][k] == pytest.approx(
        out["detuning_hz"][k], abs=0.01
    )
    assert out["operating_detuning_hz"] == pytest.approx(out["detuning_averaging_hz"][k])
    assert out["drive_bias_change_v"] < 0
