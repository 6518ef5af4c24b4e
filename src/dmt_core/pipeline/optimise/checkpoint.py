"""Saving and restoring an optimisation mid-run, so that a long run is never lost.

A checkpoint holds everything the loop's future depends on: the coefficients, Adam's moments
and step counts, both random generators' states, the iteration reached, the loss history and
the check losses that tell when the sketch is done.
Resuming from it on CPU continues to exactly the result of an uninterrupted run (tested).
Written atomically as ``.npz`` plus a JSON member; read without unpickling.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from dmt_core.data.archive import read_arrays
from dmt_core.data.atomic import atomic_path
from dmt_core.errors import DmtError, FormatError, InputError
from dmt_core.pipeline.optimise.adam import Adam, AdamState
from dmt_core.pipeline.settings.run_config import RESUMABLE


@dataclass
class LoopState:
    """The optimisation loop's whole state between two iterations."""

    iteration: int
    coefficients: torch.Tensor
    optimiser: Adam
    generator: np.random.Generator
    history: list[dict[str, float]]
    events: list[dict[str, Any]] = field(default_factory=list)
    #: Non-finite steps in a row so far (the loop stops at MAX_FAILED_STEPS).
    failures: int = 0
    #: The configured learning rate (the optimiser's may be lower after non-finite steps).
    rate_setting: float | None = None
    #: Where the settling window starts in ``checks``
    #: (:class:`~dmt_core.pipeline.optimise.settling.Settling`), and every (iteration, check loss).
    settle_start: int = 0
    checks: list[tuple[int, float]] = field(default_factory=list)
    #: Why the loop stopped with the sketch settled, or None, and the step it settled at (a
    #: resume then ends at once, or after the step size has fallen).
    settled: str | None = None
    settled_at: int | None = None
    #: The ``--settle`` threshold the loop ran under (a resume at a lower one goes on).
    settle_threshold: float | None = None


def save_checkpoint(path: Path, state: LoopState, config: dict[str, Any]) -> None:
    adam = state.optimiser
    arrays = {"coefficients": state.coefficients.detach().cpu().numpy()}
    if adam.exp_avg is not None and adam.exp_avg_sq is not None:
        arrays["exp_avg"] = adam.exp_avg.cpu().numpy()
        arrays["exp_avg_sq"] = adam.exp_avg_sq.cpu().numpy()
        arrays["adam_step"] = np.asarray(float(adam.steps))
    arrays["torch_rng"] = torch.get_rng_state().numpy()
    header = {
        "iteration": state.iteration,
        "numpy_rng": state.generator.bit_generator.state,
        "history": state.history,
        "events": state.events,
        "failures": state.failures,
        # Lowered after non-finite steps; the rest of Adam's settings come from the config.
        "learning_rate": state.optimiser.lr,
        "learning_rate_setting": state.rate_setting,
        "settle_start": state.settle_start,
        "checks": state.checks,
        "settled": state.settled,
        "settled_at": state.settled_at,
        "settle_threshold": state.settle_threshold,
        "config": config,
    }
    arrays["header"] = np.frombuffer(json.dumps(header).encode(), dtype=np.uint8)
    with atomic_path(path, force=True) as temp, open(temp, "wb") as stream:
        np.savez(stream, allow_pickle=False, **arrays)


def load_checkpoint(path: Path, identity: dict[str, Any]) -> dict[str, Any]:
    """The saved state, checked against what the run is made with: ``identity`` (its
    configuration, plugins with their options, tracks; the settings in
    :data:`~dmt_core.pipeline.settings.run_config.RESUMABLE` may differ).

    Raises:
        InputError: no checkpoint, or one made otherwise (the message lists what differs).
        FormatError: the file is damaged.
    """
    if not path.is_file():
        raise InputError(f"no checkpoint at {str(path)!r} to resume from; run without --resume")
    try:
        data = read_arrays(path, f"checkpoint {str(path)!r}")
        header = json.loads(data.pop("header").tobytes())
    except DmtError:
        raise  # the archive's own checks name the file
    except (OSError, ValueError, KeyError) as error:
        raise FormatError(f"checkpoint {str(path)!r} is damaged: {error}") from None
    changed = unresumable(header.get("config", {}), identity)
    if changed:
        shown = "; ".join(map(str, changed[:4])) + ("; ..." if len(changed) > 4 else "")
        raise InputError(
            f"checkpoint {str(path)!r} was made otherwise ({shown}); resume with the same "
            "options, plugins and tracks, or start afresh"
        )
    return {**data, **header}


@dataclass(frozen=True)
class Difference:
    """One leaf where two run identities differ: its path (``config.strokes``), both values."""

    path: str
    saved: Any
    current: Any

    def __str__(self) -> str:
        return f"{self.path or 'settings'}: {self.saved!r} -> {self.current!r}"


def unresumable(saved: dict[str, Any], current: dict[str, Any]) -> list[Difference]:
    """Where a run made as ``current`` differs from the one ``saved`` checkpointed in what a
    resume may not change (everything but :data:`~dmt_core.pipeline.settings.run_config.RESUMABLE`):
    the one rule of whether a run may resume, for :func:`load_checkpoint` and the studio.
    Identities are ``{"config": RunConfig.as_dict(), ...}`` (plugins and tracks beside)."""
    return differences(_comparable(saved), _comparable(current))


def _comparable(identity: dict[str, Any]) -> Any:
    """``identity`` as JSON sees it, without the settings a resumed run may change."""
    plain = json.loads(json.dumps(identity))
    if isinstance(plain.get("config"), dict):
        for name in RESUMABLE:
            plain["config"].pop(name, None)
    return plain


def differences(saved: Any, current: Any, where: str = "") -> list[Difference]:
    """Each leaf where two JSON values differ."""
    if isinstance(saved, dict) and isinstance(current, dict):
        found = []
        for key in sorted(set(saved) | set(current), key=str):
            found += differences(saved.get(key), current.get(key), f"{where}.{key}".lstrip("."))
        return found
    if saved == current:
        return []
    return [Difference(where, saved, current)]


def restore(
    saved: dict[str, Any],
    coefficients: torch.Tensor,
    optimiser: Adam,
    generator: np.random.Generator,
) -> tuple[int, list[dict[str, float]]]:
    """Put ``saved`` back into the live objects; returns (iteration, history); the events are
    ``saved.get("events", [])``."""
    with torch.no_grad():
        coefficients.copy_(torch.from_numpy(saved["coefficients"]))
    if "exp_avg" in saved:
        device = coefficients.device
        optimiser.load(
            AdamState(
                int(saved["adam_step"]),
                torch.from_numpy(saved["exp_avg"]).to(device),
                torch.from_numpy(saved["exp_avg_sq"]).to(device),
            )
        )
    if "learning_rate" in saved:
        # The saved rate as a share of its setting, applied to the optimiser's (the setting
        # now), so a resumed run with another learning rate keeps any lowering since.
        setting = saved.get("learning_rate_setting") or saved["learning_rate"]
        optimiser.lr *= float(saved["learning_rate"]) / float(setting)
    generator.bit_generator.state = saved["numpy_rng"]
    torch.set_rng_state(torch.from_numpy(saved["torch_rng"]))
    return int(saved["iteration"]), list(saved["history"])
