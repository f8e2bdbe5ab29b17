"""Bad paths and settings given to `cberb`: one line naming the value and what is allowed, exit 2.

In-process through ``cberb_ros.cli.main``, the console script's own entry point.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import pytest
from _cli import fails

from cberb_ros import cli

SAMPLE_BAG = Path(__file__).resolve().parents[2] / "bags" / "sine_mode_matched"


@pytest.mark.parametrize(
    "argv", [["figures", "--out"], ["demo", "--no-live", "--out"]], ids=["figures", "demo"]
)
@pytest.mark.parametrize("where", ["file", "under_file"])
def test_output_directory_that_is_a_file(
    argv: list[str], where: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    blocker = tmp_path / "taken"
    blocker.write_text("a file\n")
    target = blocker if where == "file" else blocker / "figs"
    line = fails(capsys, *argv, str(target))
    assert str(target) in line and "--out" in line and "allowed: a directory" in line, line
    assert blocker.read_text() == "a file\n"


@pytest.mark.parametrize("command", ["allan", "bag-repair", "play"])
def test_bag_commands_without_settings_refuse_set(
    command: str, capsys: pytest.CaptureFixture[str]
) -> None:
    line = fails(capsys, command, str(SAMPLE_BAG), "--set", "no_such_parameter=1")
    assert "--set" in line and "no_such_parameter=1" in line, line


def test_allan_refuses_a_bias_beyond_pull_in(capsys: pytest.CaptureFixture[str]) -> None:
    line = fails(capsys, "allan", str(SAMPLE_BAG), "--set", "vdc_sense=40")
    assert "vdc_sense=40" in line, line


def test_demo_refuses_set(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "demo"
    fails(capsys, "demo", "--no-live", "--out", str(out), "--set", "youngs_modulus=169e9")
    assert not out.exists()


@pytest.mark.parametrize("value", ["0", "-3", "2.5", "1e9", ""])
def test_transient_steps_per_period_names_the_flag(
    value: str, capsys: pytest.CaptureFixture[str]
) -> None:
    line = fails(capsys, "transient", "--omega", "1", "--steps-per-period", value)
    assert "--steps-per-period" in line and "allowed: 4 to 100000" in line, line


def test_play_takes_quiet_like_the_other_bag_commands() -> None:
    parser = cli.build_parser()
    for command in ("play", "record"):
        assert parser.parse_args([command, "x", "--quiet"]).quiet is True


def _subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return dict(action.choices)
    raise AssertionError("cberb has no subcommands")


def test_set_help_says_what_each_command_takes() -> None:
    helps = {}
    for name, sub in _subparsers(cli.build_parser()).items():
        for action in sub._actions:
            if "--set" in action.option_strings:
                helps[name] = action.help or ""
    # The commands that read no settings do not offer it.
    assert not {"allan", "record", "play", "bag-repair", "demo"} & set(helps), helps
    for name in ("pull-in", "modes", "figures", "reproduce"):
        assert "device parameter" in helps[name], (name, helps[name])
    for name in ("simulate", "replay", "budget", "ahrs"):
        assert "gyro_sim" in helps[name] and "setting" in helps[name], (name, helps[name])
    assert "quality_factor" in helps["transient"], helps["transient"]


def test_every_flag_has_help_and_physics_commands_say_their_point() -> None:
    for name, sub in _subparsers(cli.build_parser()).items():
        for action in sub._actions:
            assert action.help and action.help != argparse.SUPPRESS, (name, action.dest)
    for name in ("modes", "frequencies", "invert", "stability", "budget", "simulate"):
        description = _subparsers(cli.build_parser())[name].description or ""
        assert "Default operating point" in description, (name, description)


def test_human_output_summarises(capsys: pytest.CaptureFixture[str]) -> None:
    """No sample arrays on the terminal, no Python reprs of mappings."""
    assert cli.main(["transient", "--omega", "1", "--duration", "0.01", "--quiet"]) == 0
    text = capsys.readouterr().out
    assert len(text.splitlines()) < 20 and len(text) < 2000, text
    assert "samples: " in text and "estimate error, last quarter" in text, text
    assert cli.main(["budget"]) == 0
    text = capsys.readouterr().out
    assert "{" not in text and "[" not in text, text
