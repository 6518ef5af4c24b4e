"""Plugin selection and options as every later command will use them."""

from __future__ import annotations

from pathlib import Path

import click
from click.testing import CliRunner

from dmt_cli.plugin_options import plugin_options, plugin_selection
from dmt_core.errors import OptionError, UnknownPluginError


@click.command()
@plugin_options("tracker", "masker", "exporter")
def toy(**params: object) -> None:
    try:  # what the dmt group does for every command
        selection = plugin_selection(params, ("tracker", "masker", "exporter"))
    except (OptionError, UnknownPluginError) as error:
        raise click.UsageError(str(error)) from None
    masker = selection.create_if_chosen("masker")  # this command's default: none
    exporters = selection.create("exporter") if selection.named("exporter") else []
    threshold = getattr(masker.options, "threshold", "-") if masker else "-"
    click.echo(f"{masker.name if masker else 'none'} {threshold}")
    click.echo(" ".join(e.name for e in exporters) or "dmt")


def invoke(*args: str):
    return CliRunner().invoke(toy, list(args))


def test_defaults_and_help_list_every_type() -> None:
    result = invoke()
    assert result.exit_code == 0 and result.output.split("\n")[:2] == ["none -", "dmt"]
    help_text = invoke("--help").output
    for flag in ("--tracker", "--masker", "--exporter", "-O, --option", "--config"):
        assert flag in help_text


def test_choice_and_typed_option() -> None:
    result = invoke("--masker", "files", "-O", "masker.threshold=12")
    assert result.exit_code == 0 and result.output.startswith("files 12")


def test_config_then_command_line(tmp_path: Path) -> None:
    config = tmp_path / "c.toml"
    config.write_text('[masker]\nname = "files"\nthreshold = 40\n[tracker]\nname = "lk"\n')
    assert invoke("--config", str(config)).output.startswith("files 40")
    assert invoke("--config", str(config), "-O", "masker.threshold=5").output.startswith("files 5")
    assert invoke("--config", str(config), "--masker", "none").output.startswith("none -")
    bad = tmp_path / "bad.toml"
    bad.write_text("[painter]\nx = 1\n")
    result = invoke("--config", str(bad))
    assert result.exit_code == 2 and "unknown table [painter]" in result.output


def test_out_of_range_and_unknown_are_usage_errors() -> None:
    result = invoke("--masker", "files", "-O", "masker.threshold=900")
    assert result.exit_code == 2 and "must be <= 254, got 900" in result.output
    result = invoke("--masker", "lasso")
    assert result.exit_code == 2 and "available: auto, background, files, none" in result.output
    assert "dmt plugins" in result.output
