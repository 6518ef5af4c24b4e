"""What a batch runs: one :class:`ClipJob` per clip, from a folder of clips or a manifest.

A folder INPUT holds clips: every video file and every subfolder of images is one clip, named
after it. A manifest (``.toml`` or ``.csv``) lists clips with their own ``dmt run`` options:

- TOML: an optional ``[defaults]`` table and one ``[[clip]]`` table per clip;
- CSV: a header row naming the columns, one row per clip, empty cells left unset.

Each clip needs ``video`` and may set ``name`` (its folder under OUTROOT; default the video's
file or folder name) and any ``dmt run`` option by its long name (``strokes = 32``,
``mask = "dog_first.png"``, ``frames = "0:24"``, ``weight = ["consistency=0"]``, ``cache-targets
= true``): the vocabulary of :mod:`dmt_core.pipeline.settings.run_config`. Relative paths are
relative to the manifest's folder. Every clip's options are checked when the manifest is read,
before any clip runs.
"""

from __future__ import annotations

import csv
import hashlib
import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from dmt_core.data.text_files import read_toml
from dmt_core.data.video import IMAGE_SUFFIXES, VIDEO_SUFFIXES
from dmt_core.errors import InputError, OptionError, PluginError
from dmt_core.pipeline.settings.selection import MaskInput, RunSelection, resolve, run_layers
from dmt_core.pipeline.settings.vocabulary import PATH_OPTIONS, RunValues, run_values

#: How errors name a clip's own options (a :class:`Layer`'s source).
OPTIONS = "its options"
#: ``dmt run`` options a batch sets itself.
RESERVED = ("output", "o", "force", "resume", "quiet", "q")


@dataclass(frozen=True)
class ClipJob:
    """One clip of a batch: what its worker passes to
    :func:`dmt_core.pipeline.runner.run_selection`.

    Attributes:
        name: its folder under OUTROOT.
        inputs: file option -> the local file or folder it names (``video`` always; ``mask``,
            ``masks``, ``tracks`` where given).
        given: the clip's ``dmt run`` options as TOML-shaped values (the given layer).
        config: the tables of its ``config`` file, read by the driver (the config layer).
    """

    name: str
    inputs: Mapping[str, Path]
    given: Mapping[str, Any] = field(default_factory=dict)
    config: Mapping[str, Any] = field(default_factory=dict)

    def selection(
        self, resume: bool = False, threads: int = 0, masks: MaskInput | None = None
    ) -> RunSelection:
        """The clip's settings and plugins (``resume``: continue its checkpoint; ``threads``:
        its torch threads where neither its options nor its config file set them, 0: the run's
        default; ``masks``: its ``mask`` / ``masks`` where the worker keeps them).

        Raises:
            OptionError: a usage mistake; its ``source`` is :data:`OPTIONS` or the config's.
        """
        given = dict(self.given)
        if resume:
            given["output"] = {**given.get("output", {}), "resume": True}
        if threads and "threads" not in {**self.config.get("run", {}), **given.get("run", {})}:
            given["run"] = {**given.get("run", {}), "threads": threads}
        return resolve(run_layers(given, self.config, "its config", OPTIONS), masks)

    def digest(self) -> str:
        """Names this job's settings (its name, options and input paths): a worker's scratch
        folder and checkpoint belong to one digest."""
        text = json.dumps(
            [self.name, {k: str(v) for k, v in self.inputs.items()}, self.given, self.config],
            default=str,
            sort_keys=True,
        )
        return hashlib.sha256(text.encode()).hexdigest()[:16]


def read_jobs(source: Path, leading: Sequence[tuple[str, Any]] = ()) -> list[ClipJob]:
    """The clips of a folder or a manifest; ``leading`` ``dmt run`` options (long name,
    value: those after ``dmt batch ... --``, paths relative to the working folder) come first
    in every clip's, so the manifest's defaults and each clip's own options win over them.

    Raises:
        InputError: an unreadable manifest, a missing file, a clip's bad option.
    """
    if source.is_dir():
        rows = [{"video": str(path)} for path in clips_in_folder(source)]
        base: dict[str, Any] = {}
        folder = source
    elif source.suffix.lower() == ".toml":
        base, rows = _toml_rows(source)
        folder = source.parent
    elif source.suffix.lower() == ".csv":
        base, rows = {}, _csv_rows(source)
        folder = source.parent
    else:
        raise InputError(
            f"batch input {str(source)!r} is not a folder of clips nor a .toml / .csv manifest"
        )
    if not rows:
        hint = "video files or folders of frames"
        if source.is_dir() and any(p.suffix.lower() in IMAGE_SUFFIXES for p in source.iterdir()):
            hint = "it is one clip's frames: use dmt run, or put the folder in a folder of clips"
        raise InputError(f"batch input {str(source)!r} holds no clips ({hint})")
    after = "the options after --"
    first = _resolved(leading, Path.cwd(), after)
    alone = _values(first, after)
    _check(ClipJob("", alone.paths, alone.given), after)  # named as theirs, not a clip's
    jobs = [
        _job(first, [*base.items(), *row.items()], folder, f"{source.name} clip {number}")
        for number, row in enumerate(rows, 1)
    ]
    names = [job.name for job in jobs]
    twice = sorted({name for name in names if names.count(name) > 1})
    if twice:
        raise InputError(
            f"batch input {str(source)!r} names clips {', '.join(twice)} more than once; give "
            "each a distinct `name`"
        )
    return jobs


def clips_in_folder(folder: Path) -> list[Path]:
    """Video files and folders of images directly in ``folder``, by name."""
    found = []
    for path in sorted(folder.iterdir()):
        if (path.is_file() and path.suffix.lower() in VIDEO_SUFFIXES) or (
            path.is_dir() and any(p.suffix.lower() in IMAGE_SUFFIXES for p in path.iterdir())
        ):
            found.append(path)
    return found


def _toml_rows(path: Path) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    data = read_toml(path, f"manifest {str(path)!r}")
    unknown = sorted(set(data) - {"defaults", "clip"})
    if unknown:
        raise InputError(
            f"manifest {str(path)!r} has tables {', '.join(unknown)}; it takes [defaults] and "
            "[[clip]]"
        )
    clips = data.get("clip", [])
    if not isinstance(clips, list) or not all(isinstance(c, dict) for c in clips):
        raise InputError(f"manifest {str(path)!r}: give each clip as a [[clip]] table")
    return dict(data.get("defaults", {})), [dict(c) for c in clips]


def _csv_rows(path: Path) -> list[dict[str, Any]]:
    try:
        with path.open(newline="", encoding="utf-8") as handle:
            rows = list(csv.DictReader(handle))
    except (OSError, UnicodeDecodeError, csv.Error) as error:
        raise InputError(f"manifest {str(path)!r} is not readable CSV: {error}") from None
    return [{k.strip(): v.strip() for k, v in row.items() if k and v and v.strip()} for row in rows]


def _job(
    leading: list[tuple[str, Any]], own: list[tuple[str, Any]], folder: Path, where: str
) -> ClipJob:
    """The clip of one manifest row (``own``: the defaults, then the row), after ``leading``."""
    name = next((str(v) for k, v in reversed(own) if k == "name"), None)
    options = [*leading, *_resolved([(k, v) for k, v in own if k != "name"], folder, where)]
    values = _values(options, where)
    inputs = dict(values.paths)
    if "video" not in inputs:
        raise InputError(f"{where} has no `video`")
    config = {}
    if "config" in inputs:
        config = read_toml(inputs.pop("config"), f"{where}: config")
    video = inputs["video"]
    name = name if name is not None else (video.stem if video.is_file() else video.name)
    if not name or "/" in name or name.startswith("."):
        raise InputError(f"{where}: name {name!r} cannot be a folder name")
    job = ClipJob(name, inputs, values.given, config)
    _check(job, where)
    return job


def _resolved(
    options: Sequence[tuple[str, Any]], folder: Path, where: str
) -> list[tuple[str, Any]]:
    """``options`` with their file options' paths made absolute against ``folder`` and checked;
    refused where they set what a batch sets itself."""
    reserved = sorted({k for k, _ in options} & set(RESERVED))
    if reserved:
        raise InputError(f"{where} sets {', '.join(reserved)}: dmt batch sets these itself")
    resolved = []
    for key, value in options:
        if key in PATH_OPTIONS:
            path = Path(str(value)).expanduser()
            path = path if path.is_absolute() else folder / path
            if not path.exists():
                raise InputError(f"{where}: {key} {str(path)!r} does not exist")
            value = path
        resolved.append((key, value))
    return resolved


def _values(options: Sequence[tuple[str, Any]], where: str) -> RunValues:
    """:func:`run_values` of ``options``, its errors named by ``where``."""
    try:
        return run_values(options)
    except PluginError as error:
        raise InputError(f"{where}: {error}") from None


def _check(job: ClipJob, where: str) -> None:
    """The clip's usage mistakes (plugin names, option keys and values), before any clip runs."""
    try:
        job.selection()
    except OptionError as error:
        shown = str(error) if error.source == OPTIONS else error.located()
        raise InputError(f"{where}: {shown}") from None
    except PluginError as error:  # an unknown name, or a plugin that fails to load
        raise InputError(f"{where}: {error}") from None
