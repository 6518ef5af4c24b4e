"""Atomic writes: a reader sees either the old output or the complete new one, never half a file.

Everything dmt writes goes through :func:`atomic_path`: the caller writes to a temporary sibling of
the target (same directory, so the final rename cannot cross file systems), which is flushed to
disk and renamed over the target only when the block finishes without an exception.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path

from dmt_core.errors import InputError, OutputExistsError


def check_writable(path: str | os.PathLike[str], force: bool = False) -> Path:
    """Check that ``path`` may be written: its folder exists and it is new or ``force`` is set.

    Raises:
        OutputExistsError: the path exists and ``force`` is false.
        InputError: the parent folder is missing or not writable.
    """
    target = Path(path)
    parent = target.parent if str(target.parent) else Path(".")
    if target.exists() and not force:
        raise OutputExistsError(target)
    if not parent.is_dir():
        raise InputError(f"cannot write {str(target)!r}: folder {str(parent)!r} does not exist")
    if not os.access(parent, os.W_OK):
        raise InputError(f"cannot write {str(target)!r}: folder {str(parent)!r} is not writable")
    return target


@contextlib.contextmanager
def atomic_path(
    path: str | os.PathLike[str],
    force: bool = True,
    directory: bool = False,
    keep_suffix: bool = False,
) -> Iterator[Path]:
    """Yield a temporary path to write; on success it replaces ``path``.

    Args:
        path: the final file (or folder, with ``directory=True``).
        force: replace an existing ``path``; if false an existing path raises
            :class:`OutputExistsError` before anything is written.
        directory: yield an empty temporary folder instead of a file path.
        keep_suffix: end the temporary name with the target's suffix (``.x8f2.part.mp4``), for
            writers that pick the format from the file name.

    The temporary name starts with ``.`` and ends with ``.part`` and carries the final suffix
    before it (``.sketch.json.x8f2.part``), so tools that sniff suffixes still work on it.
    """
    target = check_writable(path, force)
    parent = target.parent
    if directory:
        temp = Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".part", dir=parent))
    else:
        suffix = ".part" + (target.suffix if keep_suffix else "")
        handle, name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=suffix, dir=parent)
        os.close(handle)
        temp = Path(name)
    try:
        yield temp
        if directory:
            _fsync_tree(temp)
            if target.exists():
                _remove(target)
        else:
            with open(temp, "rb+") as stream:
                os.fsync(stream.fileno())
            # mkstemp creates 0600 files; give the output the permissions a plain open() would.
            os.chmod(temp, 0o666 & ~_umask())
            if target.is_dir():
                shutil.rmtree(target)
        os.replace(temp, target)
        _fsync_dir(parent)
    except BaseException:
        _remove(temp)
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _remove(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path, ignore_errors=True)
    else:
        with contextlib.suppress(FileNotFoundError):
            path.unlink()


def _fsync_tree(root: Path) -> None:
    for item in root.rglob("*"):
        if item.is_file():
            with open(item, "rb+") as stream:
                os.fsync(stream.fileno())


def _fsync_dir(folder: Path) -> None:
    # Directory fsync makes the rename itself durable; not every platform allows opening one.
    with contextlib.suppress(OSError):
        fd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
