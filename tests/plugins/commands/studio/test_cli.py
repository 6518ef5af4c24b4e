"""``dmt studio`` on the command line: without its extra it says what to install; bound to
another address than the loopback one it requires a token."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest
from click.testing import CliRunner

from dmt_cli.main import cli
from dmt_plugins.commands.studio.command import loopback


def test_without_the_extra_the_command_says_what_to_install(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "starlette", None)
    result = CliRunner().invoke(cli, ["studio", str(tmp_path), "--work", str(tmp_path / "w")])
    assert result.exit_code == 1
    assert result.output.strip() == (
        "Error: dmt studio needs the studio extra: pip install 'dmt-sketch[studio]'"
    )
    assert not (tmp_path / "w").exists()


HOSTS = [
    ("127.0.0.1", True),
    ("::1", True),
    ("localhost", True),
    ("0.0.0.0", False),
    ("192.168.1.5", False),
    ("studio.lan", False),
]


@pytest.mark.parametrize(("host", "alone"), HOSTS)
def test_only_the_loopback_address_goes_without_a_token(host: str, alone: bool) -> None:
    assert loopback(host) is alone


def test_a_folder_that_does_not_exist_is_a_usage_error(tmp_path: Path) -> None:
    result = CliRunner().invoke(cli, ["studio", str(tmp_path / "nowhere")])
    assert result.exit_code == 2 and "does not exist" in result.output


def test_bad_segmenter_files_are_refused_before_serving(tmp_path: Path, monkeypatch) -> None:
    pytest.importorskip("starlette", reason="pip install 'dmt-sketch[studio]'")
    import uvicorn

    monkeypatch.setattr(uvicorn, "run", lambda *a, **k: pytest.fail("served with bad files"))
    junk = tmp_path / "junk.onnx"
    junk.write_bytes(b"not a model")
    result = CliRunner().invoke(
        cli,
        [
            "studio",
            str(tmp_path),
            "--work",
            str(tmp_path / "w"),
            "--segmenter",
            str(junk),
            str(junk),
        ],
    )
    assert result.exit_code == 1 and len(result.output.strip().splitlines()) == 1
    assert "segmenter encoder" in result.output and "is not an ONNX model" in result.output
