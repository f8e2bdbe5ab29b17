"""`cberb ahrs`'s bad input: one line on stderr and exit code 2, before any node starts."""

from __future__ import annotations

import pytest

from cberb_ros.cli import main


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["--gaussian", "stddev=-1"], "stddev=-1"),
        (["--gaussian", "colour=3"], "NAME one of stddev"),
        (["--gaussian", "bias_mean=x"], "not a number"),
        (["--chains", "cberb,imaginary"], "cberb, cberb_no_g, gaussian, ideal"),
        (["--duration-s", "0"], "--duration-s"),
        (["--set", "no_such_setting=1"], "no_such_setting"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(
    argv: list[str], words: str, capsys: pytest.CaptureFixture[str]
) -> None:
    try:
        code = main(["ahrs", *argv])
    except SystemExit as exc:  # argparse's own checks exit from the parser
        code = exc.code
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert err.startswith("cberb ahrs: error:") and words in err, err
