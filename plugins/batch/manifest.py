"""What a batch runs: one :class:`ClipJob` per clip, from a folder of clips or a manifest.

A folder INPUT holds clips: every video file and every subfolder of images is one clip, named
after it. A manifest (``.toml`` or ``.csv``) lists clips with their own ``dmt run`` options:

- TOML: an optional ``[defaults]`` table and one ``[[clip]]`` table per clip;
- CSV: a header row naming the columns, one row per clip, empty cells left unset.

Each clip needs ``video`` and may set ``name`` (its folder under OUTROOT; default the video's
file or folder name) and any ``dmt run`` option by its long name (``strokes = 32``,
``mask = "dog_first.png"``, ``frames = "0:24"``, ``weight = ["consistency=0"]``, ``cache-targets
= true``). Relative paths are relative to the manifest's folder.
"""

from __future__ import annotations

import csv
import hashlib
import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from dmt_core.errors import InputError
from dmt_core.text_files import read_toml
from dmt_core.video import IMAGE_SUFFIXES, VIDEO_SUFFIXES

#: Options whose values are files or folders: resolved against the manifest and shipped.
PATH_OPTIONS = ("video", "mask", "masks", "tracks", "config")
#: ``dmt run`` options a batch sets itself.
RESERVED = ("output", "o", "force", "resume", "quiet", "q")


@dataclass(frozen=True)
class ClipJob:
    """One clip of a batch.

    Attributes:
        name: its folder under OUTROOT.
        inputs: option -> the local file or folder it names (``video`` always).
        options: every other ``dmt run`` option, by long name, in the order given.
        leading: ``dmt run`` arguments given to ``dmt batch`` after ``--``, placed before the
            clip's own options (so a clip's single-valued option wins).
    """

    name: str
    inputs: Mapping[str, Path]
    options: tuple[tuple[str, Any], ...]
    leading: tuple[str, ...] = ()

    def run_arguments(self, local: Mapping[str, Path]) -> list[str]:
        """``dmt run`` arguments with the inputs at ``local`` (option -> path on the worker)."""
        arguments = [str(local["video"]), *self.leading]
        for key in PATH_OPTIONS:
            if key != "video" and key in local:
                arguments += [f"--{key}", str(local[key])]
        for key, value in self.options:
            arguments += _option_arguments(key, value)
        return arguments

    def digest(self) -> str:
        """Names this job's settings (its name, options and input paths): a worker's scratch
        folder and checkpoint belong to one digest."""
        text = json.dumps(
            [self.name, {k: str(v) for k, v in self.inputs.items()}, self.options, self.leading],
            default=str,
        )
        return hashlib.sha256(text.encode()).hexdigest()[:16]


def _option_arguments(key: str, value: Any) -> list[str]:
    flag = "--" + key.replace("_", "-")
    if isinstance(value, bool):
        return [flag] if value else [f"--no-{key.replace('_', '-')}"]
    if isinstance(value, list | tuple):
        return [part for item in value for part in (flag, str(item))]
    return [flag, str(value)]


def read_jobs(source: Path, leading: Sequence[str] = ()) -> list[ClipJob]:
    """The clips of a folder or a manifest; ``leading`` ``dmt run`` arguments come first in
    every clip's, so the manifest's defaults and each clip's own options win over them."""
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
    jobs = [
        _job(row, base, tuple(leading), folder, f"{source.name} clip {number}")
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
    row: Mapping[str, Any],
    base: Mapping[str, Any],
    leading: tuple[str, ...],
    folder: Path,
    where: str,
) -> ClipJob:
    values = {**base, **row}
    if "video" not in values:
        raise InputError(f"{where} has no `video`")
    reserved = sorted(set(values) & set(RESERVED))
    if reserved:
        raise InputError(f"{where} sets {', '.join(reserved)}: dmt batch sets these itself")
    inputs = {}
    for key in PATH_OPTIONS:
        if key in values:
            path = Path(str(values.pop(key))).expanduser()
            path = path if path.is_absolute() else folder / path
            if not path.exists():
                raise InputError(f"{where}: {key} {str(path)!r} does not exist")
            inputs[key] = path
    video = inputs["video"]
    name = str(values.pop("name", video.stem if video.is_file() else video.name))
    if not name or "/" in name or name.startswith("."):
        raise InputError(f"{where}: name {name!r} cannot be a folder name")
    return ClipJob(name, inputs, tuple(values.items()), leading)
