"""Presets (``--quality``): a layer beneath the config file and the command line."""

from __future__ import annotations

from typing import Any

from dmt_core.pipeline.settings.presets import quality_of
from dmt_core.pipeline.settings.selection import RunSelection, resolve, run_layers


def resolved(given: dict[str, Any], config: dict[str, Any] | None = None) -> RunSelection:
    return resolve(run_layers(given, config))


def test_the_draft_sets_its_values_where_nothing_else_does() -> None:
    selection = resolved({"run": {"quality": "draft"}})
    config = selection.config
    assert (config.quality, config.stride, config.iterations) == ("draft", 2, 80)
    plugins = selection.create_plugins(frame_count=1)
    assert plugins.tracker.name == "lk" and plugins.tracker.options.points == 300
    assert [exporter.name for exporter in plugins.exporters] == ["svg"]
    assert resolved({}).config.stride == 1


def test_the_config_file_and_the_command_line_win_over_the_preset() -> None:
    given = {"run": {"quality": "draft", "stride": 3}}
    config = {"run": {"iterations": 400}, "encoder": {"size": 160}}
    selection = resolved(given, config)
    assert (selection.config.stride, selection.config.iterations) == (3, 400)
    assert selection.create_plugins(1).encoder.options.size == 160
    # The quality may come from the config file too.
    assert resolved({}, {"run": {"quality": "draft"}}).config.stride == 2


def test_a_preset_option_belongs_to_the_plugin_it_names() -> None:
    """Another tracker chosen (on the command line or in the config file) gets its own
    defaults, not the preset's lk options."""
    for given, config in (
        ({"run": {"quality": "draft"}, "tracker": {"name": "flow"}}, {}),
        ({"run": {"quality": "draft"}}, {"tracker": {"name": "flow"}}),
    ):
        tracker = resolved(given, config).create_plugins(1).tracker
        assert tracker.name == "flow" and tracker.options.points == 2000


def test_the_config_file_s_values_go_over_the_preset_s_key_by_key() -> None:
    assert quality_of({"run": {"quality": "draft"}}, {"run": {}}) == "draft"
    assert quality_of({"run": {"quality": "draft"}}, {"run": {"quality": "full"}}) == "full"
    config = {"run": {"strokes": 8}, "tracker": {"name": "lk", "window": 9}}
    selection = resolved({"run": {"quality": "draft"}}, config)
    assert (selection.config.strokes, selection.config.stride) == (8, 2)
    tracker = selection.create_plugins(1).tracker.options
    assert (tracker.points, tracker.window) == (300, 9)


def test_the_studio_form_s_quality_is_the_same_preset() -> None:
    from dmt_plugins.commands.studio.jobs import run_selection_of

    config = run_selection_of({"quality": "draft", "iterations": 300}).config
    assert (config.stride, config.iterations) == (2, 300)  # the form's iterations win
