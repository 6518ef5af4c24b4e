"""The example's command joins ``dmt`` through the commands hook."""

from __future__ import annotations

from pathlib import Path

from click.testing import CliRunner

from dmt_cli.main import cli
from dmt_core.testing import samples


def test_the_command_is_listed_in_dmt_help() -> None:
    result = CliRunner().invoke(cli, ["--help"])
    assert result.exit_code == 0
    line = next(line for line in result.output.splitlines() if line.strip().startswith("strokes"))
    assert "Per-stroke width and travel" in line


def test_the_command_runs(tmp_path: Path) -> None:
    animation = samples.sample_animation()
    path = animation.save(tmp_path / "a.dmt")
    result = CliRunner().invoke(cli, ["strokes", str(path)])
    assert result.exit_code == 0, result.output
    rows = result.output.strip().splitlines()
    assert rows[0] == "stroke,mean_width,travel" and len(rows) == 1 + animation.num_strokes
    assert all(float(row.split(",")[2]) > 0 for row in rows[1:])  # the sample strokes move


def test_a_bad_file_gets_one_line(tmp_path: Path) -> None:
    bad = tmp_path / "bad.dmt"
    bad.write_text("not an animation")
    result = CliRunner().invoke(cli, ["strokes", str(bad)])
    assert result.exit_code == 1 and "Traceback" not in result.output
    assert len([line for line in result.output.splitlines() if line.startswith("Error")]) == 1
