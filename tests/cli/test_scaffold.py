"""``dmt plugins new``: every kind's package installs, is discovered and passes its tests."""

from __future__ import annotations

import json
import os
import site
import subprocess
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner

from dmt_cli.main import cli
from dmt_cli.scaffold import SKELETONS
from dmt_core.plugin.registry import REGISTERED_KINDS
from tests.support import REPO

KINDS = tuple(REGISTERED_KINDS)


def new(*args: object) -> object:
    return CliRunner().invoke(cli, ["plugins", "new", *map(str, args)])


@pytest.mark.parametrize("kind", KINDS)
def test_writes_the_package_with_name_and_summary_once(kind: str, tmp_path: Path) -> None:
    folder = tmp_path / "pkg"
    result = new(kind, f"my-{kind}", "-o", folder)
    assert result.exit_code == 0, result.output
    package = folder / "src" / f"dmt_my_{kind}"
    files = sorted(str(p.relative_to(folder)) for p in folder.rglob("*") if p.is_file())
    assert files == sorted(
        [
            "README.md",
            "pyproject.toml",
            "tests/test_plugin.py",
            f"src/dmt_my_{kind}/__init__.py",
            f"src/dmt_my_{kind}/plugin.py",
        ]
    )
    code = [package / "__init__.py", package / "plugin.py", folder / "pyproject.toml"]
    text = "".join(p.read_text() for p in code)
    assert text.count(SKELETONS[kind].summary.rstrip(".")) == 1, "summary written more than once"
    assert text.count(f'"my-{kind}"') == 1, "name written more than once"
    assert "${" not in text + (folder / "tests" / "test_plugin.py").read_text()


def test_refuses_taken_names_bad_names_and_existing_folders(tmp_path: Path) -> None:
    taken = new("exporter", "svg", "-o", tmp_path / "a")
    assert taken.exit_code != 0 and "already registered by dmt-sketch" in taken.output
    bad = new("exporter", "Bad_Name", "-o", tmp_path / "b")
    assert bad.exit_code != 0 and "must match" in bad.output
    builtin = new("command", "run", "-o", tmp_path / "d")
    assert builtin.exit_code != 0 and "one of dmt's own" in builtin.output
    (tmp_path / "c").mkdir()
    exists = new("exporter", "fresh", "-o", tmp_path / "c")
    assert exists.exit_code != 0 and "already exists" in exists.output
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c"]  # nothing half-written
    for result in (taken, bad, builtin, exists):
        assert "Traceback" not in result.output and len(result.output.strip().splitlines()) == 1


def test_a_keyword_name_makes_a_valid_command(tmp_path: Path) -> None:
    """``import`` is a valid dmt name but not a Python function name."""
    assert new("command", "import", "-o", tmp_path / "pkg").exit_code == 0
    source = (tmp_path / "pkg" / "src" / "dmt_import" / "plugin.py").read_text()
    compile(source, "plugin.py", "exec")
    assert 'name="import"' in source


def test_plugins_name_still_shows_a_plugin() -> None:
    """``plugins`` became a group for ``new``: ``dmt plugins NAME`` and its options still work."""
    result = CliRunner().invoke(cli, ["plugins", "--json", "lk"])
    assert result.exit_code == 0, result.output
    assert [r["name"] for r in json.loads(result.output)] == ["lk"]
    result = CliRunner().invoke(cli, ["plugins", "lk", "--type", "tracker", "--json"])
    assert [r["name"] for r in json.loads(result.output)] == ["lk"]


@pytest.mark.slow
def test_every_kind_installs_and_passes_its_own_tests(tmp_path: Path) -> None:
    """Each kind's package, installed editable (``pip install -e``) into a scratch venv that
    sees this environment's packages, passes ``pytest`` in its folder and is listed by
    ``dmt plugins`` as ok."""
    env_dir = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", env_dir], check=True)
    python = env_dir / "bin" / "python"
    scratch_site = subprocess.run(
        [python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()
    ours = [p for p in site.getsitepackages() if Path(p).is_dir()]
    lines = [f"import site; site.addsitedir({p!r})" for p in ours]
    Path(scratch_site, "this-environment.pth").write_text("\n".join(lines) + "\n")
    folders = []
    for kind in KINDS:
        folder = tmp_path / f"dmt-my-{kind}"
        assert new(kind, f"my-{kind}", "-o", folder).exit_code == 0
        folders.append(folder)
    install = [
        python,
        "-m",
        "pip",
        "install",
        "-q",
        "--no-deps",
        "--no-build-isolation",
        "--no-index",
        *[a for f in folders for a in ("-e", f)],
    ]
    run = subprocess.run(install, capture_output=True, text=True)
    assert run.returncode == 0, run.stderr[-2000:]
    environ = {**os.environ, "DMT_STRICT_PLUGINS": "1"}
    for folder in folders:
        tests = subprocess.run(
            [python, "-m", "pytest", "-q", "-p", "no:cacheprovider"],
            cwd=folder,
            capture_output=True,
            text=True,
            env=environ,
        )
        assert tests.returncode == 0, f"{folder.name}:\n{tests.stdout[-3000:]}"
    listing = subprocess.run(
        [python, "-m", "dmt_cli", "plugins", "--check", "--json"],
        capture_output=True,
        text=True,
        check=True,
    )
    found = {(r["type"], r["name"]): r["status"] for r in json.loads(listing.stdout)}
    assert all(found.get((kind, f"my-{kind}")) == "ok" for kind in KINDS), found


def test_the_reference_is_current() -> None:
    """docs/reference.md's generated parts (examples, checks, taken names) match the code:
    run ``python tools/reference_doc.py`` after changing a template or a contract."""
    import importlib.util

    path = REPO / "tools" / "reference_doc.py"
    spec = importlib.util.spec_from_file_location("reference_doc", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    text = module.DOC.read_text(encoding="utf-8")
    assert module.updated(text) == text, "docs/reference.md is stale: python tools/reference_doc.py"
