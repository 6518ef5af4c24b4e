from __future__ import annotations

import sys
from pathlib import Path

import pytest

from dmt_core import PluginConflictError, PluginError, UnknownPluginError, get_plugin, list_plugins
from dmt_core.plugin.registry import Registry
from tests.conftest import make_distribution

EXPORTER_SOURCE = """
from dataclasses import dataclass
from dmt_core import hookimpl
from dmt_core.plugin.interfaces import BaseExporter
from dmt_core.plugin.options import option


@dataclass(frozen=True)
class Options:
    level: int = option(1, "a level", minimum=0)


class {cls}(BaseExporter):
    name = "{name}"
    summary = "writes the word ok"
    suffix = ".txt"
    Options = Options

    def export(self, animation, path, fps):
        open(path, "w").write("ok")


@hookimpl
def dmt_register_exporters(register):
    register({cls})
"""


def exporter_module(name: str, cls: str = "Exporter") -> str:
    return EXPORTER_SOURCE.replace("{cls}", cls).replace("{name}", name)


def test_builtins_are_discovered_through_entry_points() -> None:
    records = {(r.type, r.name): r for r in list_plugins()}
    native = records[("exporter", "dmt")]
    assert (native.distribution, native.status) == ("dmt-sketch", "ok")
    assert ("masker", "none") in records and ("masker", "files") in records
    assert {r.type for r in list_plugins("masker")} == {"masker"}


def test_get_plugin_validates_options() -> None:
    masker = get_plugin("masker", "files", threshold="20")
    assert masker.options.threshold == 20
    with pytest.raises(PluginError, match="has no option 'thresh'"):
        get_plugin("masker", "files", thresh=3)
    known = r"unknown masker 'lasso'; available: auto, background, files, none"
    with pytest.raises(UnknownPluginError, match=known):
        get_plugin("masker", "lasso")
    with pytest.raises(PluginError, match="unknown plugin type"):
        list_plugins("painter")


def install_broken_distribution(site: Path) -> None:
    """A distribution whose entry-point module fails to import."""
    make_distribution(
        site,
        "tmpdist-broken",
        "0.3",
        {"boom": "tmpdist_broken"},
        {"tmpdist_broken": "raise ImportError('needs a GPU driver')\n"},
    )


def test_a_broken_entry_point_is_recorded_and_skipped(site: Path) -> None:
    install_broken_distribution(site)
    make_distribution(
        site,
        "tmpdist-good",
        "1.2",
        {"good": "tmpdist_good"},
        {"tmpdist_good": exporter_module("good")},
    )
    registry = Registry()
    records = {r.name: r for r in registry.records()}
    broken = records["boom"]
    assert (broken.type, broken.distribution, broken.version) == (
        "unknown",
        "tmpdist-broken",
        "0.3",
    )
    assert broken.status == "failed: ImportError: needs a GPU driver"
    assert records["good"].status == "ok" and records["good"].version == "1.2"
    assert registry.create("exporter", "good", {"level": "3"}).options.level == 3
    assert records["dmt"].status == "ok"


def test_strict_mode_reraises(site: Path) -> None:
    install_broken_distribution(site)
    with pytest.raises(ImportError, match="GPU driver"):
        Registry(environ={"DMT_STRICT_PLUGINS": "1"}).load()


def test_same_name_from_two_distributions_is_an_error_naming_both(site: Path) -> None:
    for dist in ("tmpdist-a", "tmpdist-b"):
        module = dist.replace("-", "_")
        make_distribution(site, dist, "1.0", {"x": module}, {module: exporter_module("dup")})
    registry = Registry()
    dups = [r for r in registry.records("exporter") if r.name == "dup"]
    assert len(dups) == 2
    for record in dups:
        assert "tmpdist-a 1.0 and tmpdist-b 1.0" in record.status
    with pytest.raises(PluginConflictError, match=r"tmpdist-a 1\.0 and tmpdist-b 1\.0"):
        registry.plugin_class("exporter", "dup")
    # Allow-listing one distribution resolves it; builtins always load.
    only_b = Registry(environ={"DMT_LOAD_PLUGINS": "tmpdist_b"})
    assert [r.distribution for r in only_b.records("exporter") if r.name == "dup"] == ["tmpdist-b"]
    assert "dmt" in only_b.names("exporter")
    builtin_only = Registry(environ={"DMT_LOAD_PLUGINS": ""}).records("exporter")
    assert builtin_only and {r.distribution for r in builtin_only} == {"dmt-sketch"}


def test_lazy_registration_imports_on_first_use(site: Path) -> None:
    hook = """
from dmt_core import hookimpl

@hookimpl
def dmt_register_exporters(register):
    register("tmpdist_heavy_impl:Exporter", name="heavy", summary="writes the word ok")
    register("tmpdist_heavy_impl:Exporter", name="renamed", summary="wrong name")
    register("tmpdist_heavy_impl:Missing", name="missing", summary="no such class")
"""
    make_distribution(
        site,
        "tmpdist-heavy",
        "2.0",
        {"heavy": "tmpdist_heavy"},
        {"tmpdist_heavy": hook, "tmpdist_heavy_impl": exporter_module("heavy")},
    )
    registry = Registry()
    statuses = {r.name: r.status for r in registry.records("exporter")}
    assert statuses["heavy"] == "ok" and "tmpdist_heavy_impl" not in sys.modules
    assert registry.plugin_class("exporter", "heavy").name == "heavy"
    assert "tmpdist_heavy_impl" in sys.modules
    with pytest.raises(PluginError, match="class declares name 'heavy'"):
        registry.plugin_class("exporter", "renamed")
    checked = {r.name: r.status for r in registry.check()}
    assert checked["missing"].startswith("failed: AttributeError")


def test_a_lazy_class_is_listed_from_its_source_without_importing_it(site: Path) -> None:
    """``register("module:Class")`` alone: the name and summary the class body states are read
    from the module's file, the module is imported on first use only; a class whose name is
    not a literal, or a target that is not there, is listed as failed saying what to do."""
    computed = exporter_module("unused", "Computed").replace('"unused"', '"com" + "puted"')
    hook = """
from dmt_core import hookimpl

@hookimpl
def dmt_register_exporters(register):
    register("tmpdist_read_impl:Exporter")
    register("tmpdist_read_computed:Computed")
    register("tmpdist_read_impl:Missing")
    register("tmpdist_read_nowhere:Nowhere")
"""
    make_distribution(
        site,
        "tmpdist-read",
        "1.0",
        {"read": "tmpdist_read"},
        {
            "tmpdist_read": hook,
            "tmpdist_read_impl": exporter_module("read"),
            "tmpdist_read_computed": computed,
        },
    )
    registry = Registry()
    records = {r.name: r for r in registry.records("exporter")}
    assert records["read"].status == "ok" and records["read"].summary == "writes the word ok"
    assert "tmpdist_read_impl" not in sys.modules
    assert registry.plugin_class("exporter", "read").name == "read"
    assert "a lazy registration needs the name" in records["computed"].status
    assert "defines no class 'Missing'" in records["missing"].status
    assert "cannot find module 'tmpdist_read_nowhere'" in records["nowhere"].status


def test_a_lazy_class_is_checked_against_its_registration(site: Path) -> None:
    """The class declares its name and summary; a lazy registration repeats them for the
    listing and is refused where they differ; nothing is written onto the class."""
    nameless = exporter_module("unused").replace('    name = "unused"\n', "")
    hook = """
from dmt_core import hookimpl

@hookimpl
def dmt_register_exporters(register):
    register("tmpdist_once_impl:Exporter", name="once", summary="writes the word ok")
    register("tmpdist_once_impl:Exporter", name="other", summary="another summary")
    register("tmpdist_once_nameless:Exporter", name="nameless", summary="writes the word ok")
"""
    make_distribution(
        site,
        "tmpdist-once",
        "1.0",
        {"once": "tmpdist_once"},
        {
            "tmpdist_once": hook,
            "tmpdist_once_impl": exporter_module("once"),
            "tmpdist_once_nameless": nameless,
        },
    )
    registry = Registry()
    cls = registry.plugin_class("exporter", "once")
    assert (cls.name, cls.summary) == ("once", "writes the word ok")
    statuses = {r.name: r.status for r in registry.check()}
    assert "registered as 'other' but the class declares name 'once'" in statuses["other"]
    assert "registered with summary 'another summary'" in statuses["other"]
    assert "lacks a 'name' string attribute" in statuses["nameless"]
    assert not hasattr(sys.modules["tmpdist_once_nameless"].Exporter, "name")


def test_invalid_plugins_are_reported_with_reasons(site: Path) -> None:
    source = """
from dmt_core import hookimpl


class NoExport:
    name = "Bad Name"
    summary = "two\\nlines"


@hookimpl
def dmt_register_exporters(register):
    register(NoExport)
    register("not a target", name="lazy")


@hookimpl
def dmt_register_trackers(register):
    raise RuntimeError("tracker hook exploded")
"""
    make_distribution(site, "tmpdist-bad", "0.1", {"bad": "tmpdist_bad"}, {"tmpdist_bad": source})
    records = Registry().records()
    bad = next(r for r in records if r.name == "Bad Name")
    assert "does not match" in bad.status
    assert "lacks the exporter member(s) validate, suffix, stem, export" in bad.status
    assert "summary must be one non-empty line" in bad.status
    lazy = next(r for r in records if r.name == "lazy")
    assert "is not 'module:Class'" in lazy.status
    hook = next(r for r in records if r.type == "tracker")
    assert hook.status == "failed: RuntimeError: tracker hook exploded"


def test_misspelled_hooks_are_caught(site: Path) -> None:
    source = """
from dmt_core import hookimpl

@hookimpl
def dmt_register_exporter(register):
    pass
"""
    make_distribution(
        site, "tmpdist-typo", "0.1", {"typo": "tmpdist_typo"}, {"tmpdist_typo": source}
    )
    record = next(r for r in Registry().records() if r.distribution == "tmpdist-typo")
    assert record.status.startswith("failed: PluginValidationError")
    assert "dmt_register_exporter" in record.status


def test_isolated_registry_and_late_additions() -> None:
    import types

    from dmt_core import hookimpl
    from dmt_plugins.exporters.native import NativeExporter

    module = types.ModuleType("mine")

    @hookimpl
    def dmt_register_exporters(register):
        register(NativeExporter)

    module.dmt_register_exporters = dmt_register_exporters
    registry = Registry(entry_points=False)
    assert registry.records() == []
    registry.add_plugin(module, "mine", "9")
    assert [(r.name, r.distribution, r.version) for r in registry.records()] == [
        ("dmt", "mine", "9")
    ]


def test_a_loss_without_call_is_refused() -> None:
    """``hasattr(cls, "__call__")`` is true of every class; the members are looked up in the
    classes' own dictionaries."""
    from dmt_core.plugin.validation import plugin_problems

    class NotCallable:
        name = "not-callable"
        summary = "a loss that cannot be called"
        Options = get_plugin("loss", "semantic").Options

        def validate(self) -> None:
            pass

    assert any(
        "lacks the loss member(s) __call__" in p for p in plugin_problems(NotCallable, "loss")
    )
    NotCallable.__call__ = lambda self, context: 0.0  # type: ignore[attr-defined]
    assert plugin_problems(NotCallable, "loss") == []


def test_builtin_classes_describe_themselves() -> None:
    """Imported directly, in a process where no registry ever ran, a builtin class has its
    name and summary (a library user's ``Plugins(...)`` records the same names as the CLI)."""
    import json
    import subprocess

    registry = Registry()
    expected = {}
    for record in registry.check():
        if record.distribution != "dmt-sketch" or record.type == "command":
            continue
        cls = registry.plugin_class(record.type, record.name)
        expected[f"{cls.__module__}:{cls.__qualname__}"] = [record.name, record.summary]
    script = """
import importlib, json, sys
found = {}
for target in json.loads(sys.argv[1]):
    module, _, name = target.partition(":")
    cls = getattr(importlib.import_module(module), name)
    found[target] = [getattr(cls, "name", None), getattr(cls, "summary", None)]
registry = sys.modules.get("dmt_core.plugin.registry")
assert registry is None or registry._default is None
print(json.dumps(found))
"""
    result = subprocess.run(
        [sys.executable, "-c", script, json.dumps(sorted(expected))],
        capture_output=True,
        text=True,
        timeout=300,
        check=True,
    )
    assert json.loads(result.stdout) == expected


def test_every_kind_has_its_hookspec() -> None:
    """KINDS names each kind's hook; each is a documented hookspec (and commands' too)."""
    from dmt_core.plugin import hookspecs

    for hook in hookspecs.HOOK_TYPES:
        function = getattr(hookspecs, hook, None)
        assert function is not None and function.__doc__, f"no hookspec {hook}"
