"""Every flag of every `cberb` subcommand, given hostile values: exit 0 or 2, never a traceback.

The walk reads the parser itself, so a flag added later is walked too. Commands that answer
in milliseconds run whole (``cberb_ros.cli.main``); the others, whose valid input starts
minutes of work or a ROS graph, are parsed only, which is where their flags are judged. A
bag path goes through the whole command: a path that is no bag is refused before any work.
"""

from __future__ import annotations

import argparse
import contextlib
import io

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cberb_ros import cli

# Whole runs: each answers in well under a second.
FAST = ("pull-in", "modes", "frequencies", "invert", "match", "stability", "budget")
# transient runs whole on its short base run, except under the flags that scale its work
# or write a file (a hostile text is a file name in the current directory).
SCALING = {"transient": ("--duration", "--steps-per-period", "--plot-amplitude", "--plot")}
# Positionals naming a bag: refused quickly when the path is no bag.
BAG_COMMANDS = ("replay", "allan", "play", "bag-repair")

PATH_TAG = "@@path:"  # longer than any drawn text, so only the path strategy makes it
HOSTILE = [
    "nan",
    "NaN",
    "inf",
    "-inf",
    "1e400",
    "-1",
    "-1e308",
    "1e308",
    "0",
    "",
    " ",
    "abc",
    "0x10",
    "1,5",
    "--json",
    "=",
    "youngs_modulus=",
    "no_such=1",
    "gap=nan",
    "vdc_sense=40",
]


@pytest.fixture(scope="module")
def paths(tmp_path_factory: pytest.TempPathFactory) -> dict[str, str]:
    root = tmp_path_factory.mktemp("walk")
    (root / "a_file").write_text("not a bag, not a directory\n")
    (root / "a_dir").mkdir()
    return {
        "file": str(root / "a_file"),
        "dir": str(root / "a_dir"),
        "under_file": str(root / "a_file" / "x"),
        "absent": str(root / "absent"),
    }


def _subparsers() -> dict[str, argparse.ArgumentParser]:
    for action in cli.build_parser()._actions:
        if isinstance(action, argparse._SubParsersAction):
            return dict(action.choices)
    raise AssertionError("cberb has no subcommands")


SUBPARSERS = _subparsers()


def _flags(sub: argparse.ArgumentParser) -> list[argparse.Action]:
    return [
        a
        for a in sub._actions
        if a.option_strings and not isinstance(a, argparse._HelpAction) and a.nargs != 0
    ]


FLAGS = sorted((name, a.option_strings[-1]) for name, p in SUBPARSERS.items() for a in _flags(p))


def _base(command: str, paths: dict[str, str]) -> list[str]:
    """The least a command needs besides the flag under test (valid values)."""
    out = paths["absent"]
    return {
        "frequencies": ["--omega", "1"],
        "invert": ["--lower-hz", "20000", "--upper-hz", "20001"],
        "figures": ["--out", out],
        "transient": ["--omega", "1", "--duration", "0.001"],
        "simulate": ["--profile", "sine", "--duration", "1", "--output", out],
        "record": [out],
        **{c: [paths["dir"]] for c in BAG_COMMANDS},
    }.get(command, [])


def _run(argv: list[str], whole: bool) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = cli.main(argv) if whole else (cli.build_parser().parse_args(argv) and 0)
        except SystemExit as exc:
            code = int(exc.code or 0)
    return code, out.getvalue(), err.getvalue()


def _assert_clean(argv: list[str], code: int, err: str) -> None:
    assert "Traceback" not in err, (argv, err)
    assert code in (0, 2), (argv, code, err)
    if code == 2:
        lines = err.strip().splitlines()
        assert len(lines) == 1, (argv, err)
        reason = lines[0].partition("error:")[2].strip()
        assert reason, (argv, err)


value_of = st.one_of(
    st.sampled_from(HOSTILE),
    st.sampled_from(["file", "dir", "under_file"]).map(lambda k: PATH_TAG + k),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(min_value=-(10**20), max_value=10**20).map(str),
    st.text(max_size=6),
)


@settings(
    max_examples=400, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(flag=st.sampled_from(FLAGS), value=value_of)
def test_every_flag_answers_hostile_values(
    flag: tuple[str, str], value: str, paths: dict[str, str]
) -> None:
    command, option = flag
    if value.startswith(PATH_TAG):
        value = paths[value.removeprefix(PATH_TAG)]
    argv = [command, *_base(command, paths), f"{option}={value}"]
    whole = command in FAST or (command in SCALING and option not in SCALING[command])
    if whole:
        argv += ["--json", *(["--quiet"] if command == "transient" else [])]
    code, _out, err = _run(argv, whole=whole)
    _assert_clean(argv, code, err)


@pytest.mark.parametrize("command", BAG_COMMANDS)
@pytest.mark.parametrize("which", ["file", "dir", "under_file", "absent", "empty"])
def test_bag_positional_that_is_no_bag_is_refused(
    command: str, which: str, paths: dict[str, str]
) -> None:
    argv = [command, "" if which == "empty" else paths[which]]
    code, _out, err = _run(argv, whole=True)
    _assert_clean(argv, code, err)
    assert code == 2, (argv, err)


@pytest.mark.parametrize("command", ["figures", "demo"])
@pytest.mark.parametrize("which", ["file", "under_file"])
def test_output_directory_that_cannot_be_one_is_refused(
    command: str, which: str, paths: dict[str, str]
) -> None:
    argv = [command, "--out", paths[which], *(["--no-live"] if command == "demo" else [])]
    code, _out, err = _run(argv, whole=True)
    _assert_clean(argv, code, err)
    assert code == 2 and paths[which] in err, (argv, err)
