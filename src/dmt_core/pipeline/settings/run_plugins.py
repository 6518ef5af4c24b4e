"""The plugins one run composes, and which ones it uses unless told otherwise."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

from dmt_core.pipeline.settings.run_config import DEFAULT_WEIGHTS

if TYPE_CHECKING:
    from dmt_core.plugin.interfaces import Encoder, Exporter, Loss, Masker, Rasterizer, Tracker
    from dmt_core.plugin.registry import Registry

#: The plugin of each type a command uses when none is chosen (every command reads this).
DEFAULT_PLUGINS: Mapping[str, str] = MappingProxyType(
    {"tracker": "lk", "masker": "auto", "encoder": "kornia", "rasterizer": "soft"}
)
#: The formats ``dmt run`` writes when no ``--exporter`` is given.
DEFAULT_EXPORTERS: tuple[str, ...] = ("svg", "lottie", "gif")


@dataclass(frozen=True)
class Plugins:
    """The plugin instances of one run.

    Attributes:
        tracker, masker, encoder, rasterizer: one instance each.
        exporters: the formats written beside ``animation.dmt`` (may be empty).
        losses: loss name -> instance; a run uses those with a non-zero weight in its
            :class:`~dmt_core.pipeline.settings.run_config.RunConfig`.
    """

    tracker: Tracker
    masker: Masker
    encoder: Encoder
    rasterizer: Rasterizer
    exporters: tuple[Exporter, ...] = ()
    losses: Mapping[str, Loss] = field(default_factory=dict)

    @classmethod
    def create(
        cls,
        weights: Mapping[str, float] = DEFAULT_WEIGHTS,
        exporters: tuple[str, ...] = DEFAULT_EXPORTERS,
        registry: Registry | None = None,
        **names: str,
    ) -> Plugins:
        """Instances with default options from the registry: ``names`` picks a plugin per type
        (``tracker="flow"``), the rest are :data:`DEFAULT_PLUGINS`; one loss per non-zero
        weight.

        Raises:
            UnknownPluginError: a name no installed plugin has.
            OptionError: a keyword that is not a plugin type of a run (``trackr=``).
        """
        from dmt_core.errors import OptionError
        from dmt_core.plugin.registry import default_registry

        unknown = sorted(set(names) - set(DEFAULT_PLUGINS))
        if unknown:
            raise OptionError(
                f"Plugins.create got {', '.join(map(repr, unknown))}; it chooses "
                f"{', '.join(DEFAULT_PLUGINS)} (and takes exporters=, weights=)"
            )
        registry = registry or default_registry()
        chosen = {**DEFAULT_PLUGINS, **names}
        singles = {kind: registry.create(kind, chosen[kind]) for kind in DEFAULT_PLUGINS}
        return cls(
            **singles,
            exporters=tuple(registry.create("exporter", name) for name in exporters),
            losses=create_losses(weights, registry),
        )

    def validate(self) -> None:
        """Every plugin's :meth:`~dmt_core.plugin.interfaces.PluginProtocol.validate` (model files,
        folders), so that a bad one is refused before anything is computed or written."""
        for plugin in (*self.singles().values(), *self.exporters, *self.losses.values()):
            plugin.validate()

    def singles(self) -> dict[str, Any]:
        """Type -> instance of the four single plugins."""
        return {kind: getattr(self, kind) for kind in DEFAULT_PLUGINS}

    def describe_singles(self) -> dict[str, Any]:
        """Type -> name and options of the four single plugins (the animation's metadata)."""
        return {kind: describe_plugin(plugin) for kind, plugin in self.singles().items()}

    def describe(self) -> dict[str, Any]:
        """What decides a run's result: each plugin's name and options, and the losses'
        (recorded in run.json and compared on ``--resume``)."""
        losses = {name: describe_plugin(loss) for name, loss in self.losses.items()}
        return {**self.describe_singles(), "losses": losses}


def create_losses(weights: Mapping[str, float], registry: Registry) -> dict[str, Loss]:
    """One loss plugin (default options) per non-zero weight, in the weights' order."""
    return {name: registry.create("loss", name) for name, weight in weights.items() if weight}


def describe_plugin(plugin: Any) -> dict[str, Any]:
    """``{"name": ..., "options": {key: value as -O would write it}}``."""
    from dmt_core.plugin.options import format_value

    options = getattr(plugin, "options", None)
    values = {}
    if options is not None and hasattr(options, "__dataclass_fields__"):
        values = {k: format_value(getattr(options, k)) for k in options.__dataclass_fields__}
    return {"name": getattr(plugin, "name", type(plugin).__name__), "options": values}
