"""Presets (``--quality``): a layer beneath the config file and the command line."""

from __future__ import annotations

from dmt_core.pipeline.presets import PRESETS, beneath, quality_of
from dmt_core.pipeline.selection import Choices


def test_the_draft_sets_its_values_where_nothing_else_does() -> None:
    choices = Choices.from_values({"run": {"quality": "draft"}})
    config = choices.run_config()
    assert (config.quality, config.stride, config.iterations) == ("draft", 2, 80)
    plugins = choices.plugins(config)
    assert plugins.tracker.name == "lk" and plugins.tracker.options.points == 300
    assert [exporter.name for exporter in plugins.exporters] == ["svg"]
    assert Choices.from_values({}).run_config().stride == 1


def test_the_config_file_and_the_command_line_win_over_the_preset() -> None:
    given = {"run": {"quality": "draft", "stride": 3}}
    config = {"run": {"iterations": 400}, "encoder": {"size": 160}}
    choices = Choices.from_values(given, config)
    run = choices.run_config()
    assert (run.stride, run.iterations) == (3, 400)
    assert choices.plugins(run).encoder.options.size == 160
    # The quality may come from the config file too.
    assert Choices.from_values({}, {"run": {"quality": "draft"}}).run_config().stride == 2


def test_a_preset_option_belongs_to_the_plugin_it_names() -> None:
    """Another tracker chosen (on the command line or in the config file) gets its own
    defaults, not the preset's lk options."""
    for given, config in (
        ({"run": {"quality": "draft"}, "tracker": {"name": "flow"}}, {}),
        ({"run": {"quality": "draft"}}, {"tracker": {"name": "flow"}}),
    ):
        choices = Choices.from_values(given, config)
        tracker = choices.plugins(choices.run_config()).tracker
        assert tracker.name == "flow" and tracker.options.points == 2000


def test_layers_merge_table_by_table() -> None:
    assert quality_of({"run": {"quality": "draft"}}, {"run": {}}) == "draft"
    assert quality_of({"run": {"quality": "draft"}}, {"run": {"quality": "full"}}) == "full"
    merged = beneath("draft", {"run": {"strokes": 8}, "tracker": {"name": "lk", "window": 9}})
    assert merged["run"] == {**PRESETS["draft"]["run"], "strokes": 8}
    assert merged["tracker"] == {"name": "lk", "points": 300, "window": 9}
    assert beneath("full", {"run": {"strokes": 8}}) == {"run": {"strokes": 8}}


def test_the_studio_form_s_quality_is_the_same_preset() -> None:
    from dmt_plugins.commands.studio.jobs import run_choices

    choices = run_choices({"quality": "draft", "iterations": 300})
    config = choices.run_config()
    assert (config.stride, config.iterations) == (2, 300)  # the form's iterations win
