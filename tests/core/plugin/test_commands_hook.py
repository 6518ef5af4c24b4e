"""Commands are plugins too: ``dmt_register_commands`` adds subcommands, lazily, and a broken
one never takes the others down."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from click.testing import CliRunner

from dmt_cli.main import cli
from tests.conftest import make_distribution

COMMANDS = """
import click
from dmt_core import hookimpl


@click.command()
@click.argument("word")
def shout(word):
    "Print WORD in capitals."
    click.echo(word.upper())


@hookimpl
def dmt_register_commands(register):
    register(shout)
    register("tmpdist_cmd_heavy:hello", name="hello", summary="say hello (imported lazily)")
    register("tmpdist_cmd_missing:gone", name="gone", summary="a command that cannot import")
"""

HEAVY = """
import click
IMPORTED = True


@click.command()
def hello():
    "Say hello."
    click.echo("hello")
"""


def install(site: Path) -> None:
    make_distribution(
        site,
        "tmpdist-cmd",
        "1.0",
        {"cmds": "tmpdist_cmd"},
        {"tmpdist_cmd": COMMANDS, "tmpdist_cmd_heavy": HEAVY},
    )


def test_plugin_commands_join_the_group(site: Path) -> None:
    install(site)
    listing = CliRunner().invoke(cli, ["--help"])
    assert listing.exit_code == 0
    for name in ("shout", "hello", "gone", "encoder"):
        assert f"  {name} " in listing.output, listing.output
    assert "tmpdist_cmd_heavy" not in sys.modules, "--help imported a lazy command"
    assert CliRunner().invoke(cli, ["shout", "hi"]).output == "HI\n"
    assert CliRunner().invoke(cli, ["hello"]).output == "hello\n"


def test_a_broken_command_answers_in_one_line_and_spares_the_rest(site: Path) -> None:
    install(site)
    result = CliRunner().invoke(cli, ["gone"])
    assert result.exit_code == 1 and "Traceback" not in result.output
    assert "command 'gone'" in result.output and "tmpdist_cmd_missing" in result.output
    assert CliRunner().invoke(cli, ["shout", "ok"]).exit_code == 0
    records = CliRunner().invoke(cli, ["plugins", "--type", "command", "--check", "--json"])
    assert '"name": "gone"' in records.output and "failed" in records.output


def test_a_plugin_cannot_replace_a_builtin_command(site: Path) -> None:
    source = COMMANDS.replace("def shout(word)", "def run(word)").replace(
        "register(shout)", "register(run)"
    )
    make_distribution(
        site,
        "tmpdist-cmd",
        "1.0",
        {"cmds": "tmpdist_cmd"},
        {"tmpdist_cmd": source, "tmpdist_cmd_heavy": HEAVY},
    )
    result = CliRunner().invoke(cli, ["run", "--help"])
    assert "Turn VIDEO" in result.output  # still the builtin
    listing = CliRunner().invoke(cli, ["plugins", "--type", "command", "--json"])
    (record,) = [r for r in json.loads(listing.output) if r["name"] == "run"]
    assert record["status"].startswith("refused: named like dmt's own command 'run'"), record


def test_help_imports_no_torch_with_builtin_commands() -> None:
    code = (
        "import sys\nfrom dmt_cli.main import main\n"
        "try:\n    main(['--help'])\nexcept SystemExit:\n    pass\n"
        "assert 'torch' not in sys.modules, 'torch imported'\n"
        "assert 'dmt_plugins.encoders.commands' not in sys.modules, 'a lazy command imported'\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, capture_output=True)
