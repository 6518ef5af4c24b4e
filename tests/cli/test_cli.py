from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner

from dmt_cli.main import cli
from dmt_core import SketchAnimation, __version__
from dmt_core.testing import samples
from tests.conftest import make_distribution
from tests.support import REPO

RECORD_KEYS = ["type", "name", "summary", "distribution", "version", "status"]


def run(*args: str) -> object:
    return CliRunner().invoke(cli, list(args))


@pytest.fixture
def animation_file(tmp_path: Path) -> Path:
    return samples.sample_animation().save(tmp_path / "in.dmt")


def run_dmt(*args: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "dmt_cli", *args],
        capture_output=True,
        text=True,
        env={**os.environ, **(env or {})},
        timeout=120,
    )


def test_version_both_ways() -> None:
    assert run("--version").output.strip() == f"dmt, version {__version__}"
    result = run_dmt("--version")
    assert result.returncode == 0 and __version__ in result.stdout


def test_plugins_json_has_exactly_the_documented_keys() -> None:
    result = run("plugins", "--json")
    assert result.exit_code == 0
    records = json.loads(result.stdout)
    assert records and all(list(r) == RECORD_KEYS for r in records)
    native = [r for r in records if (r["type"], r["name"]) == ("exporter", "dmt")]
    assert native and native[0]["distribution"] == "dmt-sketch" and native[0]["status"] == "ok"


def test_plugins_table_filter_and_details() -> None:
    result = run("plugins", "--type", "masker")
    assert result.exit_code == 0
    assert "files" in result.stdout and "exporter" not in result.stdout
    details = run("plugins", "files")
    assert details.exit_code == 0 and "threshold" in details.stdout and "127" in details.stdout
    assert run("plugins", "nothing-like-it").exit_code == 2


def test_export_round_trips_the_native_file(animation_file: Path, tmp_path: Path) -> None:
    out = tmp_path / "out.dmt"
    result = run("export", str(animation_file), "--exporter", "dmt", "-o", str(out), "--quiet")
    assert result.exit_code == 0, result.output
    assert result.stderr == ""
    assert SketchAnimation.load(out) == SketchAnimation.load(animation_file)


def test_export_reports_progress_on_stderr(animation_file: Path, tmp_path: Path) -> None:
    result = run("export", str(animation_file), "--exporter", "dmt", "-o", str(tmp_path / "o.dmt"))
    assert result.exit_code == 0 and "exporting" in result.stderr


def test_export_refuses_to_overwrite_without_force(animation_file: Path, tmp_path: Path) -> None:
    out = tmp_path / "out.dmt"
    out.write_text("precious")
    result = run("export", str(animation_file), "--exporter", "dmt", "-o", str(out), "-q")
    assert result.exit_code == 1
    assert (
        result.stderr.strip()
        == f"Error: output '{out}' already exists; pass --force to overwrite it"
    )
    assert out.read_text() == "precious"
    forced = run(
        "export", str(animation_file), "--exporter", "dmt", "-o", str(out), "-q", "--force"
    )
    assert forced.exit_code == 0 and SketchAnimation.load(out)


def test_export_several_formats_into_a_folder(animation_file: Path, tmp_path: Path) -> None:
    pytest.importorskip("dmt_plugin_example")
    out = tmp_path / "out"
    result = run(
        "export",
        str(animation_file),
        "--exporter",
        "dmt",
        "--exporter",
        "csv",
        "-O",
        "exporter.precision=1",
        "--fps-out",
        "24",
        "-o",
        str(out),
        "-q",
    )
    assert result.exit_code == 0, result.output
    assert sorted(p.name for p in out.iterdir()) == ["sketch.csv", "sketch.dmt"]
    rows = (out / "sketch.csv").read_text().splitlines()
    assert len(rows) == 1 + 24 * 3 * 4  # header + frames x strokes x points
    assert all(len(value.split(".")[1]) == 1 for value in rows[1].split(",")[5:8])


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--exporter", "cvs"], "unknown exporter 'cvs'; available:"),
        (["--exporter", "dmt", "-O", "exporter.level=3"], "has no option 'level'"),
        (["--exporter", "dmt", "-O", "exporter"], "is not TYPE.KEY=VALUE"),
        (["--exporter", "dmt", "-O", "painter.size=3"], "unknown plugin type 'painter'"),
        (["--exporter", "dmt", "-O", "tracker.points=3"], "this command uses no tracker"),
        (["--exporter", "dmt", "-O", "exporter.svg.precision=3"], "not selected"),
        ([], "choose at least one --exporter"),
        (["--exporter", "dmt", "--fps-out", "0"], "--fps-out"),
    ],
)
def test_usage_errors_exit_2(animation_file: Path, tmp_path: Path, extra, message) -> None:
    result = run("export", str(animation_file), "-o", str(tmp_path / "x.dmt"), *extra)
    assert result.exit_code == 2, result.output
    assert message in result.stderr
    assert "Traceback" not in result.output
    assert not (tmp_path / "x.dmt").exists()


def test_bad_option_values_are_usage_errors(animation_file: Path, tmp_path: Path) -> None:
    masker_values = run("plugins", "--type", "painter")
    assert masker_values.exit_code == 2
    pytest.importorskip("dmt_plugin_example")
    result = run(
        "export",
        str(animation_file),
        "--exporter",
        "csv",
        "-O",
        "exporter.precision=lots",
        "-o",
        str(tmp_path / "x.csv"),
    )
    assert result.exit_code == 2
    assert "option 'precision': 'lots' is not an integer (expected int)" in result.stderr


def test_config_file_selects_and_configures(animation_file: Path, tmp_path: Path) -> None:
    pytest.importorskip("dmt_plugin_example")
    config = tmp_path / "dmt.toml"
    config.write_text(
        '[exporter]\nnames = ["csv"]\n[exporter.csv]\nheader = false\nprecision = 0\n'
    )
    out = tmp_path / "t.csv"
    args = ["export", str(animation_file), "--config", str(config), "-o", str(out), "-q"]
    assert run(*args).exit_code == 0
    first = out.read_text().splitlines()[0]
    assert first.startswith("0,0.000000,0.000000,0,0,") and "." not in first.split(",")[5]
    # -O wins over the config file.
    result = run(*args, "--force", "-O", "exporter.csv.header=true")
    assert result.exit_code == 0 and out.read_text().startswith("frame,")
    config.write_text("[exporter\n")
    broken = run(*args, "--force")
    assert broken.exit_code == 2 and "--config" in broken.stderr


def test_runtime_errors_are_one_line_exit_1(tmp_path: Path) -> None:
    missing = tmp_path / "missing.dmt"
    result = run("export", str(missing), "--exporter", "dmt", "-o", str(tmp_path / "o.dmt"))
    assert result.exit_code == 1
    assert result.stderr.strip() == f"Error: animation file '{missing}' does not exist"
    debug = run("--debug", "export", str(missing), "--exporter", "dmt", "-o", str(tmp_path / "o"))
    assert debug.exit_code == 1 and type(debug.exception).__name__ == "InputError"


def test_a_broken_third_party_plugin_breaks_no_command(
    site: Path, animation_file: Path, tmp_path: Path
) -> None:
    make_distribution(
        site,
        "tmpdist-broken",
        "0.3",
        {"boom": "tmpdist_broken"},
        {"tmpdist_broken": "import a_module_that_does_not_exist\n"},
    )
    env = {"PYTHONPATH": os.pathsep.join([str(site), os.environ.get("PYTHONPATH", "")])}
    listing = run_dmt("plugins", "--json", env=env)
    assert listing.returncode == 0, listing.stderr
    broken = [r for r in json.loads(listing.stdout) if r["distribution"] == "tmpdist-broken"]
    assert broken == [
        {
            "type": "unknown",
            "name": "boom",
            "summary": "",
            "distribution": "tmpdist-broken",
            "version": "0.3",
            "status": "failed: ModuleNotFoundError: No module named 'a_module_that_does_not_exist'",
        }
    ]
    table = run_dmt("plugins", env={**env, "COLUMNS": "250"})
    assert table.returncode == 0 and "tmpdist-broken" in table.stdout
    assert run_dmt("--help", env=env).returncode == 0
    out = tmp_path / "copy.dmt"
    export = run_dmt("export", str(animation_file), "--exporter", "dmt", "-o", str(out), env=env)
    assert export.returncode == 0 and out.exists()
    strict = run_dmt("plugins", env={**env, "DMT_STRICT_PLUGINS": "1"})
    assert strict.returncode != 0 and "a_module_that_does_not_exist" in strict.stderr


def test_cli_import_loads_no_plugin_and_listing_imports_no_torch() -> None:
    code = (
        "import sys\n"
        "import dmt_cli.main\n"
        "from dmt_core.plugin.registry import default_registry\n"
        "assert not default_registry()._loaded, 'plugins loaded at import time'\n"
        "from click.testing import CliRunner\n"
        "for args in (['--help'], ['plugins', '--json'], ['plugins'], ['export', '--help']):\n"
        "    assert CliRunner().invoke(dmt_cli.main.cli, args).exit_code == 0, args\n"
        "assert 'torch' not in sys.modules, 'torch imported'\n"
        "assert 'cv2' not in sys.modules, 'cv2 imported'\n"
    )
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 0, result.stderr


def test_a_note_is_said_once_when_dmt_runs_inside_a_dmt_command(capsys) -> None:
    """A program with root logging (Ray's workers have it) running a dmt command inside
    another: each note is one line, during the inner command and after it."""
    import logging
    import sys

    from dmt_cli.main import notes_on_stderr

    logger, root = logging.getLogger("dmt.test"), logging.getLogger()
    program_handler = logging.StreamHandler(sys.stderr)
    root.addHandler(program_handler)
    try:
        with notes_on_stderr():
            with notes_on_stderr():
                logger.info("inside")
            logger.info("after")
    finally:
        root.removeHandler(program_handler)
    said = capsys.readouterr().err
    assert said.count("inside") == 1 and said.count("after") == 1, said


def test_the_run_option_table_in_the_docs_states_the_real_defaults() -> None:
    """docs/cli.md lists dmt run's settings with their defaults: each row whose default is a
    plain value (a number or a word) must be RunConfig's, and each row's choices its field's."""
    import dataclasses
    import re
    import typing

    from dmt_core.pipeline.settings.run_config import RunConfig

    fields = {f.name: f for f in dataclasses.fields(RunConfig)}
    text = (REPO / "docs" / "cli.md").read_text()
    rows = re.findall(r"^\| `(--[^`]+)` \| `(\w+)` \| ([^|]+) \|$", text, re.MULTILINE)
    checked = 0
    for flag, name, default in rows:
        if name not in fields:
            continue
        actual, stated = fields[name].default, re.split(r"[ :]", default.strip())[0]
        shown = ("on" if actual else "off") if isinstance(actual, bool) else str(actual)
        if isinstance(actual, str | int | float) and re.fullmatch(r"[\w.]+", stated):
            assert stated == shown, f"docs/cli.md says {name} defaults to {stated}"
            checked += 1
        choices = re.fullmatch(r"--[\w-]+ ([a-z-]+(?:\\\|[a-z-]+)+)", flag)
        if choices:
            allowed = typing.get_args(typing.get_type_hints(RunConfig)[name])
            assert set(choices.group(1).split("\\|")) == set(allowed), flag
    assert checked >= 6
