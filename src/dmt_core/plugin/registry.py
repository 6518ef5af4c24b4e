"""Plugin discovery and lookup: pluggy hooks fed by the ``dmt`` entry-point group.

What makes a class a plugin is decided in :mod:`dmt_core.plugin.validation`; this module finds,
records and imports them.

Loading is lazy and cached: nothing happens until the first call that needs a plugin. Each entry
point is loaded on its own; one that fails to import, fails validation or raises in its hook is
recorded with the reason and skipped, so a broken package never takes the CLI down. Environment:

- ``DMT_LOAD_PLUGINS=dist-a,dist-b``: load third-party plugins only from these distributions
  (an empty value loads none); dmt's builtins always load.
- ``DMT_STRICT_PLUGINS=1``: re-raise the first plugin failure instead of recording it.
"""

from __future__ import annotations

import builtins
import dataclasses
import importlib
import importlib.metadata as metadata
import os
import re
import threading
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import pluggy

from dmt_core.errors import PluginConflictError, PluginError, UnknownPluginError
from dmt_core.plugin import hookspecs
from dmt_core.plugin.declared import declared
from dmt_core.plugin.interfaces import COMMAND, NAME_PATTERN, REGISTERED_KINDS
from dmt_core.plugin.options import build_options
from dmt_core.plugin.validation import registration_problems, target_problems

BUILTIN_DISTRIBUTION = "dmt-sketch"
LOCAL_DISTRIBUTION = "<local>"
_TARGET_PATTERN = re.compile(r"^[A-Za-z_][\w.]*:[A-Za-z_][\w.]*$")


@dataclass(frozen=True)
class PluginRecord:
    """One line of ``dmt plugins``.

    Attributes:
        type: the plugin type (``"exporter"``, ...), or ``"unknown"`` for an entry point that
            failed before registering anything.
        name: the plugin's name (the entry point's name for a failed entry point).
        summary: its one-line summary.
        distribution: the installed distribution that provides it.
        version: that distribution's version.
        status: ``"ok"`` or ``"failed: <reason>"``.
    """

    type: str
    name: str
    summary: str
    distribution: str
    version: str
    status: str

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    def as_dict(self) -> dict[str, str]:
        return dataclasses.asdict(self)


@dataclass
class _Entry:
    type: str
    name: str
    summary: str
    distribution: str
    version: str
    target: str
    cls: builtins.type[Any] | None = None
    failure: str | None = None
    rivals: tuple[str, ...] = ()

    def record(self) -> PluginRecord:
        status = "ok" if self.failure is None else f"failed: {self.failure}"
        return PluginRecord(
            self.type, self.name, self.summary, self.distribution, self.version, status
        )


class Registry:
    """A plugin manager and the plugins registered through it.

    Args:
        entry_points: discover installed packages through the ``dmt`` entry-point group. Pass
            False for an isolated registry (contract tests), then add plugins with
            :meth:`add_plugin`.
        environ: the environment to read ``DMT_LOAD_PLUGINS`` / ``DMT_STRICT_PLUGINS`` from.
    """

    def __init__(self, entry_points: bool = True, environ: Mapping[str, str] | None = None) -> None:
        self._use_entry_points = entry_points
        self._environ = os.environ if environ is None else environ
        self._lock = threading.RLock()
        self._reset()

    def _reset(self) -> None:
        self._pm = pluggy.PluginManager(hookspecs.PROJECT_NAME)
        self._pm.add_hookspecs(hookspecs)
        self._entries: dict[tuple[str, str], list[_Entry]] = {}
        self._failures: list[PluginRecord] = []
        self._sources: dict[str, tuple[str, str]] = {}  # pluggy plugin name -> (dist, version)
        self._collected: set[tuple[str, str]] = set()  # (hook, pluggy plugin name) already called
        self._pending: list[Any] = []
        self._loaded = False

    @property
    def strict(self) -> bool:
        return self._environ.get("DMT_STRICT_PLUGINS", "") not in ("", "0")

    # -- loading ---------------------------------------------------------------------------

    def refresh(self) -> None:
        """Forget everything and discover again on next use (after installing a package)."""
        with self._lock:
            pending = list(self._pending)
            self._reset()
            self._pending = pending

    def add_plugin(
        self,
        plugin: Any,
        distribution: str = LOCAL_DISTRIBUTION,
        version: str = "",
        name: str | None = None,
    ) -> None:
        """Add a plugin object (a module or object with ``@hookimpl`` functions) by hand.

        It joins the next (or current) load exactly as an entry point would.
        """
        with self._lock:
            item = (plugin, distribution, version, name)
            self._pending.append(item)
            if self._loaded:
                self._register_source(*item)
                self._collect()

    def load(self) -> None:
        """Discover and register all plugins, once; later calls return at once."""
        with self._lock:
            if self._loaded:
                return
            self._loaded = True
            if self._use_entry_points:
                for entry_point, dist, version in self._entry_points():
                    self._load_entry_point(entry_point, dist, version)
            for item in self._pending:
                self._register_source(*item)
            self._collect()

    def _entry_points(self) -> Iterable[tuple[metadata.EntryPoint, str, str]]:
        allowed = self._environ.get("DMT_LOAD_PLUGINS")
        allow = (
            None if allowed is None else {_normalise(d) for d in allowed.split(",") if d.strip()}
        )
        seen: set[tuple[str, str]] = set()
        found = []
        for entry_point in metadata.entry_points(group=hookspecs.ENTRY_POINT_GROUP):
            dist = getattr(entry_point, "dist", None)
            dist_name = dist.metadata["Name"] if dist is not None else "?"
            version = dist.version if dist is not None else ""
            key = (_normalise(dist_name), entry_point.name)
            if key in seen:
                continue  # the same distribution found twice on sys.path
            seen.add(key)
            builtin = _normalise(dist_name) == BUILTIN_DISTRIBUTION
            if allow is not None and not builtin and _normalise(dist_name) not in allow:
                continue
            found.append((entry_point, dist_name, version))
        # Builtins first, then third parties alphabetically: a stable order for every listing.
        found.sort(
            key=lambda item: (_normalise(item[1]) != BUILTIN_DISTRIBUTION, item[1], item[0].name)
        )
        return found

    def _load_entry_point(self, entry_point: metadata.EntryPoint, dist: str, version: str) -> None:
        try:
            plugin = entry_point.load()
        except Exception as error:
            if self.strict:
                raise
            self._failures.append(_failure("unknown", entry_point.name, dist, version, error))
            return
        self._register_source(plugin, dist, version, f"{dist}:{entry_point.name}")

    def _register_source(self, plugin: Any, dist: str, version: str, name: str | None) -> None:
        plugin_name = name or f"{dist}:{getattr(plugin, '__name__', type(plugin).__name__)}"
        try:
            self._pm.register(plugin, name=plugin_name)
            self._pm.check_pending()
        except Exception as error:
            if self._pm.is_registered(plugin):
                self._pm.unregister(plugin)
            if self.strict:
                raise
            label = plugin_name.split(":", 1)[-1]
            self._failures.append(_failure("unknown", label, dist, version, error))
            return
        self._sources[plugin_name] = (dist, version)

    def _collect(self) -> None:
        """Call every registration hook of every plugin not yet collected."""
        for hook_name, plugin_type in hookspecs.HOOK_TYPES.items():
            caller = getattr(self._pm.hook, hook_name)
            for impl in caller.get_hookimpls():  # registration order
                marker = (hook_name, impl.plugin_name)
                if marker in self._collected:
                    continue
                self._collected.add(marker)
                dist, version = self._sources[impl.plugin_name]
                register = self._make_register(plugin_type, dist, version)
                try:
                    impl.function(**{arg: register for arg in impl.argnames})
                except Exception as error:
                    if self.strict:
                        raise
                    label = impl.plugin_name.split(":", 1)[-1]
                    self._failures.append(_failure(plugin_type, label, dist, version, error))

    def _make_register(self, plugin_type: str, dist: str, version: str) -> Callable[..., None]:
        def register(target: Any, *, name: str | None = None, summary: str | None = None) -> None:
            entry = self._entry_for(plugin_type, target, name, summary, dist, version)
            rivals = self._entries.setdefault((plugin_type, entry.name), [])
            rivals.append(entry)
            if len(rivals) > 1:
                owners = " and ".join(
                    sorted(f"{e.distribution} {e.version}".strip() for e in rivals)
                )
                message = (
                    f"{plugin_type} {entry.name!r} is registered by both {owners}; "
                    "uninstall one, or choose with DMT_LOAD_PLUGINS"
                )
                if self.strict:
                    raise PluginConflictError(message)
                for rival in rivals:
                    rival.failure = message
                    rival.rivals = tuple(e.distribution for e in rivals)

        return register

    def _entry_for(
        self,
        plugin_type: str,
        target: Any,
        name: str | None,
        summary: str | None,
        dist: str,
        version: str,
    ) -> _Entry:
        if isinstance(target, str):
            problems = []
            if not _TARGET_PATTERN.match(target):
                problems.append(f"target {target!r} is not 'module:Class'")
            elif plugin_type != COMMAND and (name is None or summary is None):
                found = declared(target)  # the class states them: read, not imported
                name, summary = name or found.name, found.summary if summary is None else summary
                if found.problem:
                    problems.append(found.problem)
            missing = [k for k, v in (("name", name), ("summary", summary)) if v is None]
            if missing and not problems:
                what = " and ".join(missing)
                problems.append(
                    f"a lazy registration needs the {what}: as string literals in the class "
                    f"body, or {', '.join(k + '=' for k in missing)} (a command's)"
                )
            entry = _Entry(plugin_type, name or "", summary or "", dist, version, target)
            if not entry.name:
                entry.name = target.rsplit(":", 1)[-1].lower()
        else:
            cls_name = getattr(target, "name", None)
            entry = _Entry(
                plugin_type,
                str(name or cls_name or getattr(target, "__name__", "?")),
                str(getattr(target, "summary", summary or "")),
                dist,
                version,
                f"{getattr(target, '__module__', '?')}:{getattr(target, '__qualname__', '?')}",
                cls=target if isinstance(target, type) else None,
            )
            if plugin_type == COMMAND:
                entry.cls = target  # the command object itself
                if hasattr(target, "get_short_help_str"):
                    entry.summary = summary or target.get_short_help_str(limit=80)
            problems = target_problems(target, plugin_type)
            if name and cls_name:
                problems += registration_problems(target, name)
        checked_on_class = plugin_type != COMMAND and isinstance(target, type)
        if not checked_on_class and not NAME_PATTERN.match(entry.name):
            problems.append(f"name {entry.name!r} does not match {NAME_PATTERN.pattern}")
        if problems:
            entry.failure = "; ".join(problems)
            if self.strict:
                raise PluginError(f"{plugin_type} {entry.name!r} from {dist}: {entry.failure}")
        return entry

    # -- queries ---------------------------------------------------------------------------

    def records(self, plugin_type: str | None = None) -> list[PluginRecord]:
        """Every plugin (and every failed entry point), optionally of one type only."""
        self.load()
        _check_type(plugin_type)
        rows = [e.record() for group in self._entries.values() for e in group]
        rows += self._failures
        if plugin_type is not None:
            rows = [r for r in rows if r.type == plugin_type]
        order = {t: i for i, t in enumerate(REGISTERED_KINDS)}
        return sorted(rows, key=lambda r: (order.get(r.type, len(order)), r.name, r.distribution))

    def names(self, plugin_type: str) -> list[str]:
        """Names of the usable plugins of one type."""
        return sorted({r.name for r in self.records(plugin_type) if r.ok})

    def plugin_class(self, plugin_type: str, name: str) -> builtins.type[Any]:
        """The class of plugin ``name``, importing it on first use.

        Raises:
            UnknownPluginError: no such plugin (the message lists the available ones).
            PluginConflictError: two distributions provide it.
            PluginError: it failed to import or validate.
        """
        self.load()
        _check_type(plugin_type)
        group = self._entries.get((plugin_type, name))
        if not group:
            raise UnknownPluginError(plugin_type, name, self.names(plugin_type))
        entry = group[0]
        if entry.rivals:
            raise PluginConflictError(entry.failure or "")
        if entry.cls is None and entry.failure is None:
            self._import(entry)
        if entry.failure is not None:
            raise PluginError(
                f"{plugin_type} {name!r} from {entry.distribution} is broken: {entry.failure}"
            )
        assert entry.cls is not None
        return entry.cls

    def command(self, name: str) -> Any:
        """The click command ``name`` registered through ``dmt_register_commands``, imported on
        first use (raises as :meth:`plugin_class` does)."""
        return self.plugin_class(COMMAND, name)

    def create(self, plugin_type: str, name: str, options: Mapping[str, Any] | None = None) -> Any:
        """A configured instance of plugin ``name``, options converted and validated."""
        cls = self.plugin_class(plugin_type, name)
        built = build_options(cls.Options, dict(options or {}), f"{plugin_type} {name!r}")
        return cls(built)

    def check(self) -> list[PluginRecord]:
        """Import every lazily registered plugin so that its status is known; return records."""
        self.load()
        for group in self._entries.values():
            for entry in group:
                if entry.cls is None and entry.failure is None:
                    self._import(entry)
        return self.records()

    def _import(self, entry: _Entry) -> None:
        module_name, _, attribute = entry.target.partition(":")
        try:
            target: Any = importlib.import_module(module_name)
            for part in attribute.split("."):
                target = getattr(target, part)
        except Exception as error:
            if self.strict:
                raise
            entry.failure = _failed(error)
            return
        problems = target_problems(target, entry.type)
        if entry.type == COMMAND:
            declared = getattr(target, "name", None)
            if declared != entry.name:
                problems.append(f"registered as {entry.name!r} but is named {declared!r}")
        elif isinstance(target, type):
            problems += registration_problems(target, entry.name, entry.summary)
        if problems:
            entry.failure = "; ".join(problems)
            if self.strict:
                raise PluginError(f"{entry.type} {entry.name!r}: {entry.failure}")
            return
        entry.cls = target


def _check_type(plugin_type: str | None) -> None:
    if plugin_type is not None and plugin_type not in REGISTERED_KINDS:
        raise PluginError(
            f"unknown plugin type {plugin_type!r}; types: {', '.join(REGISTERED_KINDS)}"
        )


def _failure(
    plugin_type: str, name: str, dist: str, version: str, error: BaseException
) -> PluginRecord:
    return PluginRecord(plugin_type, name, "", dist, version, f"failed: {_failed(error)}")


def _failed(error: BaseException) -> str:
    text = str(error).strip().splitlines()
    return f"{type(error).__name__}: {text[0]}" if text else type(error).__name__


def _normalise(dist: str) -> str:
    return re.sub(r"[-_.]+", "-", dist).lower()


_default: Registry | None = None
_default_lock = threading.Lock()


def default_registry() -> Registry:
    """The process-wide registry over installed packages (created on first use)."""
    global _default
    with _default_lock:
        if _default is None:
            _default = Registry()
        return _default


def list_plugins(type: str | None = None) -> list[PluginRecord]:
    """All installed plugins (of one ``type`` if given), with their load status."""
    return default_registry().records(type)


def get_plugin(type: str, name: str, **options: Any) -> Any:
    """A configured instance of an installed plugin; options validated as on the CLI."""
    return default_registry().create(type, name, options)
