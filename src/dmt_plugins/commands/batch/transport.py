"""Files to and from workers as bytes, so a batch needs no filesystem shared with its workers.

A packed path is ``{"name": its base name, "folder": bool, "files": {relative path: bytes}}``;
everything travels through Ray's object store, so one clip's files must fit in it (Ray's
default store is 30% of a node's memory).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any


def pack(path: Path) -> dict[str, Any]:
    """A file or a folder (its files, recursively) as bytes."""
    if path.is_dir():
        files = {
            str(p.relative_to(path)): p.read_bytes() for p in sorted(path.rglob("*")) if p.is_file()
        }
        return {"name": path.name, "folder": True, "files": files}
    return {"name": path.name, "folder": False, "files": {path.name: path.read_bytes()}}


def unpack(packed: dict[str, Any], into: Path) -> Path:
    """Write ``packed`` under ``into``; returns the file's or folder's new path."""
    write_files(packed["files"], into / packed["name"] if packed["folder"] else into, into)
    return into / packed["name"]


def write_files(files: dict[str, bytes], folder: Path, within: Path | None = None) -> None:
    """Write :func:`collect`'s ``files`` (relative path -> bytes) under ``folder``; a path
    leaving ``within`` (default: ``folder``) is refused."""
    bound = (within or folder).resolve()
    for relative, data in files.items():
        target = (folder / relative).resolve()
        if bound not in target.parents:
            raise ValueError(f"packed path {relative!r} leaves its folder")
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_bytes(data)


def collect(folder: Path) -> dict[str, bytes]:
    """Every file under ``folder`` (relative path -> bytes)."""
    return {
        str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()
    }
