"""The help a first run reads: every command's summary whole in `dmt --help` at 80 columns,
and `dmt plugins` one line per plugin when piped."""

from __future__ import annotations

from click.testing import CliRunner

from dmt_cli.main import cli


def test_command_summaries_are_not_cut_off() -> None:
    output = CliRunner().invoke(cli, ["--help"], terminal_width=80).output
    commands = output.split("Commands:")[1].strip().splitlines()
    assert all(not line.rstrip().endswith("...") for line in commands), commands
    assert all(len(line.split(None, 1)) == 2 for line in commands), "a summary wrapped"


def test_plugins_listing_is_one_line_per_plugin_when_piped() -> None:
    output = CliRunner().invoke(cli, ["plugins"]).output.splitlines()
    assert output[0].split() == ["type", "name", "status", "from", "summary"]
    lk = next(line for line in output if line.split()[:2] == ["tracker", "lk"])
    assert "pyramidal Lucas-Kanade" in lk and lk.split()[2] == "ok"


def test_run_help_groups_every_option_and_shows_plugin_choices() -> None:
    import click

    from dmt_cli.help import OTHER
    from dmt_cli.run_cmd import GROUPS, run_command

    with click.Context(run_command) as ctx:
        grouped = run_command.grouped_params(ctx)
    other = grouped[OTHER]
    assert len(other) == 1 and "--help" in other[0].opts, "an option of dmt run has no group"
    assert list(grouped)[:-1] == list(GROUPS)
    output = CliRunner().invoke(cli, ["run", "--help"], terminal_width=100).output
    for title in GROUPS:
        assert f"\n{title}:\n" in output
    assert "[default: lk; one of: " in output and "overlay" in output
    assert "Example: dmt run clip.mp4 --mask" in output
