"""The checks every plugin type shares, and the plumbing the typed contracts build on."""

from __future__ import annotations

import dataclasses
import types
from collections.abc import Mapping
from pathlib import Path
from typing import Any, ClassVar

import pytest

from dmt_core.plugin.hookspecs import hookimpl
from dmt_core.plugin.interfaces import KINDS
from dmt_core.plugin.options import build_options, format_value
from dmt_core.plugin.registry import Registry, default_registry
from dmt_core.plugin.validation import (
    name_problems,
    options_problems,
    plugin_problems,
    summary_problems,
)


class PluginContract:
    """Base of the six contracts. Subclass a typed contract, not this.

    Class attributes to set:
        plugin: the plugin class under test (required).
        distribution: the distribution that registers it through the ``dmt`` entry-point group;
            set it to also check that an installed copy is discovered under ``plugin.name``.
        expected_failures: ``{"test_name": "reason"}`` marks checks known to fail as strict
            xfail (they must fail, so a fixed plugin is noticed).

    Methods to override (fixtures as methods: each receives a scratch folder):
        make_options(tmp_path): the options the behaviour checks use (default: the defaults).
        make_plugin(tmp_path): the instance under test (default: ``plugin(make_options(...))``).
    """

    plugin: ClassVar[type[Any]]
    plugin_type: ClassVar[str] = ""
    distribution: ClassVar[str | None] = None
    expected_failures: ClassVar[Mapping[str, str]] = {}

    # -- fixtures as methods ---------------------------------------------------------------

    def make_options(self, tmp_path: Path) -> Any:
        return self.plugin.Options()

    def make_plugin(self, tmp_path: Path) -> Any:
        return self.plugin(self.make_options(tmp_path))

    @pytest.fixture
    def instance(self, tmp_path: Path) -> Any:
        """The configured plugin under test."""
        return self.make_plugin(tmp_path)

    @pytest.fixture(autouse=True)
    def _expected_failure(self, request: pytest.FixtureRequest) -> None:
        reason = self.expected_failures.get(request.node.originalname or request.node.name)
        if reason is not None:
            request.node.add_marker(pytest.mark.xfail(reason=reason, strict=True))

    # -- checks ----------------------------------------------------------------------------

    def test_is_a_valid_plugin_class(self) -> None:
        """Everything the registry refuses a plugin for (:func:`dmt_core.plugin.validation.
        plugin_problems`): the checks below, and every member of its type."""
        problems = plugin_problems(self.plugin, self.plugin_type)
        assert not problems, "; ".join(problems)

    def test_name_is_valid(self) -> None:
        """``name`` matches ``^[a-z][a-z0-9-]*$`` (what users type after ``--tracker`` and the
        like), on the class itself."""
        problems = name_problems(self.plugin)
        assert not problems, "; ".join(problems)

    def test_summary_is_one_line(self) -> None:
        """``summary`` is one non-empty line of at most 120 characters (``dmt plugins`` shows
        it)."""
        problems = summary_problems(self.plugin)
        assert not problems, "; ".join(problems)

    def test_options_are_documented_frozen_dataclass(self) -> None:
        """``Options`` is a frozen dataclass whose every field has a default and help text
        (``option()``)."""
        problems = options_problems(self.plugin)
        assert not problems, "; ".join(problems)

    def test_default_options_construct(self) -> None:
        """``plugin(plugin.Options())`` builds and keeps the options as ``.options``."""
        instance = self.plugin(self.plugin.Options())
        assert isinstance(instance.options, self.plugin.Options)

    def test_options_round_trip_through_strings(self) -> None:
        """Every default, written as on the command line (-O type.key=value), parses back."""
        defaults = self.plugin.Options()
        for f in dataclasses.fields(defaults):
            value = getattr(defaults, f.name)
            text = format_value(value)
            parsed = build_options(self.plugin.Options, {f.name: text}, "contract")
            assert getattr(parsed, f.name) == value, (
                f"option {f.name!r}: {value!r} -> {text!r} -> {getattr(parsed, f.name)!r}"
            )

    def test_satisfies_protocol(self, instance: Any) -> None:
        """An instance satisfies its type's protocol in ``dmt_core.plugin.interfaces``."""
        assert isinstance(instance, KINDS[self.plugin_type].protocol)

    def test_registers_under_declared_name(self) -> None:
        """Registered through the hook in an isolated registry, it is listed as ok under its own
        name and created as this class."""
        registry = Registry(entry_points=False)
        registry.add_plugin(_registering_module(self.plugin_type, self.plugin), "contract-test")
        records = registry.records(self.plugin_type)
        assert [(r.name, r.status) for r in records] == [(self.plugin.name, "ok")]
        created = registry.create(self.plugin_type, self.plugin.name)
        assert isinstance(created, self.plugin)

    def test_discovered_through_entry_points(self) -> None:
        """With ``distribution`` set: the installed distribution registers this class under its name
        through the ``dmt`` entry points."""
        if self.distribution is None:
            pytest.skip(
                "discovery through entry points is not checked: set `distribution = "
                "'<your dist>'` on the test class"
            )
        registry = default_registry()
        matches = [
            r
            for r in registry.records(self.plugin_type)
            if r.name == self.plugin.name and r.distribution == self.distribution
        ]
        assert matches, (
            f"{self.plugin_type} {self.plugin.name!r} is not registered by an installed "
            f"{self.distribution!r} (is the package installed, with a 'dmt' entry point?)"
        )
        assert matches[0].status == "ok", matches[0].status
        assert registry.plugin_class(self.plugin_type, self.plugin.name) is self.plugin


def _registering_module(plugin_type: str, cls: type) -> types.ModuleType:
    module = types.ModuleType(f"dmt_contract_{plugin_type}")
    hook_name = KINDS[plugin_type].hook

    def register_hook(register: Any) -> None:
        register(cls)

    register_hook.__name__ = hook_name
    setattr(module, hook_name, hookimpl(register_hook))
    return module
