"""The tables in README.md and docs/nodes.md that restate code are what the code says."""

from __future__ import annotations

from pathlib import Path

from cberb_ros import docgen

ROOT = Path(__file__).resolve().parents[1]


def test_generated_tables_match_the_code() -> None:
    for rel in docgen.FILES:
        text = (ROOT / rel).read_text(encoding="utf-8")
        assert docgen.blocks(text), f"{rel} has no generated block"
        assert docgen.render(text) == text, f"{rel}: tables out of date; run `make docs`"


def test_check_fails_on_drift(tmp_path: Path) -> None:
    for rel in docgen.FILES:
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        text = (ROOT / rel).read_text(encoding="utf-8")
        (tmp_path / rel).write_text(text.replace("| `vdc_sense` |", "| `vdc_sense_v` |"))
    assert docgen.main(["--check", "--root", str(tmp_path)]) == 1
    assert docgen.main(["--root", str(tmp_path)]) == 0  # rewrites
    assert docgen.main(["--check", "--root", str(tmp_path)]) == 0


def test_every_setting_is_in_both_tables() -> None:
    from cberb_ros.sensor.settings import SETTINGS

    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    nodes = (ROOT / "docs/nodes.md").read_text(encoding="utf-8")
    for s in SETTINGS:
        assert f"`{s.name}`" in readme and f"`{s.name}`" in nodes, s.name
