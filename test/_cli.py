"""Running ``cberb`` in-process in tests: the one rule for a refusal.

Tests import this module as ``_cli`` (test/conftest.py puts this directory on ``sys.path``).
"""

from __future__ import annotations

import pytest

from cberb_ros import cli


def fails(capsys: pytest.CaptureFixture[str], *argv: str) -> str:
    """Run ``cberb argv``; assert exit 2, one non-empty stderr line and no stdout; return it."""
    try:
        code = cli.main(list(argv))
    except SystemExit as exc:  # argparse errors
        code = int(exc.code or 0)
    out, err = capsys.readouterr()
    assert code == 2, (argv, out, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].strip(), err
    assert "Traceback" not in err and out == ""
    return lines[0]
