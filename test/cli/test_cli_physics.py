"""The `cberb` command line as a user runs it: console script, JSON contract, exit codes."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cberb_ros.model import DeviceParameters, OperatingPoint, coupled_frequencies

CBERB = shutil.which("cberb") or str(Path(sys.executable).with_name("cberb"))


def run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [CBERB, *args], capture_output=True, text=True, timeout=120, env=os.environ.copy()
    )


def run_json(*args: str) -> dict:
    proc = run(*args, "--json")
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.strip().splitlines()
    assert len(lines) == 1, "--json prints exactly one JSON object"
    return json.loads(lines[0])


def test_pull_in_json_keys_and_values() -> None:
    out = run_json("pull-in")
    assert set(out) >= {"drive_v", "sense_v"}
    assert 34.2 < out["sense_v"] < 34.4 and 34.2 < out["drive_v"] < 34.4
    out169 = run_json("pull-in", "--set", "youngs_modulus=169e9")
    assert abs(out169["sense_v"] / 35.263 - 1) < 5e-4
    assert abs(out169["drive_v"] / 35.263 - 1) < 5e-4


def test_modes_ascending_and_biased() -> None:
    out = run_json("modes", "--modes", "3")
    for key in ("drive_hz", "sense_hz"):
        assert len(out[key]) == 3 and out[key] == sorted(out[key])
    biased = run_json("modes", "--vdc-sense", "20", "--vdc-drive", "10")
    assert biased["sense_hz"][0] < out["sense_hz"][0]
    assert biased["drive_hz"][0] < out["drive_hz"][0]


def test_frequencies_then_invert_round_trip_through_the_cli() -> None:
    freq = run_json(
        "frequencies", "--omega", "-2", "0.5", "2", "--vdc-drive", "10", "--vdc-sense", "5"
    )
    assert freq["omega_rad_s"] == [-2.0, 0.5, 2.0]
    assert freq["lower_hz"][0] == freq["lower_hz"][2], "even in Omega"
    for omega, lo, hi, whirl in zip(
        freq["omega_rad_s"], freq["lower_hz"], freq["upper_hz"], freq["whirl"], strict=True
    ):
        out = run_json(
            "invert",
            "--lower-hz",
            repr(lo),
            "--upper-hz",
            repr(hi),
            "--whirl",
            str(whirl),
            "--vdc-drive",
            "10",
            "--vdc-sense",
            "5",
        )
        np.testing.assert_allclose(out["omega_rad_s"], omega, rtol=1e-6)


def test_invert_whirl_flips_sign() -> None:
    op = OperatingPoint(DeviceParameters(), 0.0, 0.0)
    sw = coupled_frequencies(op, 50.0)
    args = [
        "invert",
        "--lower-hz",
        repr(float(sw.lower_hz)),
        "--upper-hz",
        repr(float(sw.upper_hz)),
    ]
    plus = run_json(*args)["omega_rad_s"]
    minus = run_json(*args, "--whirl", "-1")["omega_rad_s"]
    assert plus == pytest.approx(50.0, rel=1e-8)
    assert minus == -plus


def test_match_gives_zero_split() -> None:
    out = run_json("match", "--vdc-sense", "0")
    assert set(out) >= {"vdc_drive", "vdc_sense", "split_hz"}
    assert out["vdc_sense"] == 0.0 and 0 < out["vdc_drive"] < 34.3
    assert abs(out["split_hz"]) < 1e-6
    again = run_json("match", "--vdc-drive", str(out["vdc_drive"]))
    assert again["vdc_sense"] == pytest.approx(0.0, abs=1e-5)


@pytest.mark.parametrize("sense_v", ["0", "2", "5", "8"])
def test_match_round_trips_through_the_printed_digits(sense_v: str) -> None:
    """The vdc_drive that `cberb match` prints, typed back, gives the sense bias again.

    At 0 V the round trip is decided within the frequencies' round-off (model.numerics):
    the printed drive bias may leave the drive frequency a few ulp above the unbiased sense
    frequency, and that is a match at zero bias, on every BLAS kernel.
    """
    proc = run("match", "--vdc-sense", sense_v)
    assert proc.returncode == 0, proc.stderr
    lines = dict(line.split(": ", 1) for line in proc.stdout.splitlines())
    back = run_json("match", "--vdc-drive", lines["vdc_drive"])
    assert back["vdc_sense"] == pytest.approx(float(sense_v), abs=1e-4)
    assert abs(back["split_hz"]) < 1e-6


def test_an_unmatchable_bias_names_its_margin_in_hz_and_v() -> None:
    proc = run("match", "--vdc-drive", "11.28")
    assert proc.returncode == 2 and len(proc.stderr.splitlines()) == 1
    msg = proc.stderr
    assert "Hz above the unbiased sense frequency" in msg and "V more" in msg, msg
    needed = float(msg.split("vdc_drive >= ")[1].split(" V")[0])
    assert 11.28 < needed < 11.2804
    assert run_json("match", "--vdc-drive", repr(needed))["vdc_sense"] < 1e-4


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["modes", "--vdc-sense", "nan"], "nan"),
        (["modes", "--vdc-sense", "inf"], "inf"),
        (["modes", "--vdc-drive", "abc"], "abc"),
        (["modes", "--vdc-sense", "-1"], "-1"),
        (["modes", "--vdc-sense", "40"], "pull-in"),
        (["modes", "--vdc-drive", "34.31"], "pull-in"),
        (["pull-in", "--set", "youngs_modulus=-1"], "youngs_modulus"),
        (["pull-in", "--set", "no_such=1"], "no_such"),
        (["pull-in", "--set", "gap=abc"], "abc"),
        (["pull-in", "--set", "eccentricity=2e-4"], "eccentricity"),
        (["frequencies", "--omega", "nan"], "nan"),
        (["frequencies", "--omega", "96000"], "instability"),
        (["invert", "--lower-hz", "1000", "--upper-hz", "1001"], "no spin rate"),
        (["invert", "--lower-hz", "14890.98", "--upper-hz", "15148.29"], "no spin rate"),
        (["invert", "--lower-hz", "15148", "--upper-hz", "14890"], "upper_hz"),
        (["invert", "--lower-hz", "1", "--upper-hz", "2", "--whirl", "3"], "3"),
        (["match", "--vdc-drive", "0"], "vdc_drive"),
        (["modes", "--modes", "0"], "0"),
        (["nonsense"], "nonsense"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(args: list[str], needle: str) -> None:
    proc = run(*args)
    assert proc.returncode == 2, proc
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert "Traceback" not in proc.stderr
    assert needle in lines[0]
    assert proc.stdout == ""


def test_figures_writes_png_and_csv(tmp_path: Path) -> None:
    out = run_json("figures", "--out", str(tmp_path), "--quiet")
    files = {Path(f).name for f in out["files"]}
    for n in range(2, 8):
        assert any(f.startswith(f"fig{n}_") and f.endswith(".png") for f in files)
        assert any(f.startswith(f"fig{n}_") and f.endswith(".csv") for f in files)
    for f in out["files"]:
        assert Path(f).stat().st_size > 100
    # The CSV of Fig. 2 ends at pull-in with a frequency near zero.
    data = np.genfromtxt(tmp_path / "fig2_first_frequency_vs_bias.csv", delimiter=",", names=True)
    assert data["sense_hz"][0] > 14000 and data["sense_hz"][-1] < 0.05 * data["sense_hz"][0]


def test_reproduce_table_has_paper_and_ours() -> None:
    rows = run_json("reproduce")["rows"]
    assert rows and {"quantity", "paper", "ours", "command"} <= set(rows[0])


def test_budget_reports_acceleration_sensitivity_per_device_axis() -> None:
    """`cberb budget` JSON: the acceleration terms per device axis; text: one line each."""
    out = run_json("budget")
    for key in (
        "g_sensitivity_rad_s_per_m_s2",
        "g2_sensitivity_rad_s_per_m2_s4",
        "g_dead_band_rad_s_per_m_s2",
        "g_rate_error_at_1g_rad_s",
    ):
        assert set(out[key]) == {"axial", "sense", "drive"}, key
    assert out["g_dead_band_rad_s_per_m_s2"]["drive"] > 0.1  # rad/s per m/s^2, at rest
    text = run("budget").stdout
    assert "g_sensitivity_rad_s_per_m_s2: axial=" in text
