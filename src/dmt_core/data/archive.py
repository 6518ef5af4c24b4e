"""Zip archives of arrays (``.npz`` tracks, checkpoints, ``.dmt`` members) read without trusting
them: everything a member declares is checked before anything is decompressed.

A file a user downloads can declare gigabytes in a few compressed kilobytes (a decompression
bomb), or an array header that does not match the bytes behind it. ``numpy.load`` decompresses
a member before anything can look at it; :class:`ArrayArchive` instead reads each ``.npy``
member's header (its first bytes, at most :data:`HEADER_BYTES`) and refuses, with the member's
declared shape, dtype and size in the message, an archive whose

- member count exceeds ``members``;
- arrays hold Python objects (they need unpickling, which dmt never does);
- header disagrees with the member's size in the zip directory (truncated or forged);
- array is larger than ``array_bytes``, or all arrays together exceed ``total_bytes``;
- array expands more than ``bomb_ratio`` times its compressed size while larger than
  ``bomb_floor_bytes`` (real numeric data compresses far less; all-zero or all-True arrays of
  that size are not real inputs, and a file saved uncompressed, ``numpy.savez``, never trips it).

Reading an accepted member then decompresses exactly its declared bytes, so memory is bounded
by what was accepted. The limits are listed with their reasons in docs/errors.md.

Writing goes through :func:`write_member`, the one way dmt stores a zip member (fixed
timestamp, deflated), so that identical content makes identical files.
"""

from __future__ import annotations

import os
import zipfile
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType

import numpy as np

from dmt_core.errors import FormatError, InputError

#: The most bytes of an .npy header dmt reads (numpy's own default bound for untrusted files).
HEADER_BYTES = 10_000


@dataclass(frozen=True)
class ArchiveLimits:
    """What an archive of arrays may declare (see the module; defaults are generous for real
    clips: 2 GiB is 100 000 frames x 2 500 points of float32 positions)."""

    members: int = 64
    array_bytes: int = 2 * 2**30
    total_bytes: int = 4 * 2**30
    text_bytes: int = 16 * 2**20
    bomb_ratio: float = 200.0
    bomb_floor_bytes: int = 64 * 2**20


LIMITS = ArchiveLimits()


def size_text(count: int) -> str:
    """Bytes as people read them: ``7.5 GiB``, ``12 KiB``."""
    value, unit = float(count), "bytes"
    for name in ("KiB", "MiB", "GiB", "TiB"):
        if value < 1024:
            break
        value, unit = value / 1024, name
    return f"{value:.0f} {unit}" if unit == "bytes" or value >= 100 else f"{value:.1f} {unit}"


@dataclass(frozen=True)
class ArrayHeader:
    """One ``.npy`` member's declaration: its name without ``.npy``, shape, dtype, data bytes."""

    name: str
    shape: tuple[int, ...]
    dtype: np.dtype
    nbytes: int

    def describe(self) -> str:
        """``100000 x 10000 x 2 float32 (7.5 GiB)``."""
        dims = " x ".join(str(d) for d in self.shape) or "scalar"
        return f"{dims} {self.dtype} ({size_text(self.nbytes)})"


class ArrayArchive:
    """An open zip of ``.npy`` members (and small text members) whose declarations passed the
    limits; :meth:`read` decodes one array, :meth:`read_text` one other member. ``where``
    names the file in messages; ``kind`` says what it should have been when it is no zip.

    Raises (on opening):
        InputError: the file does not exist or is not a zip archive.
        FormatError: a declaration breaks a limit or disagrees with the archive.
    """

    def __init__(
        self,
        file: str | os.PathLike[str],
        where: str,
        limits: ArchiveLimits = LIMITS,
        kind: str = "a zip archive (.npz)",
    ) -> None:
        self.file, self.where, self.limits = Path(file), where, limits
        if not self.file.is_file():
            raise InputError(f"{where} does not exist")
        if not zipfile.is_zipfile(self.file):
            # np.load would take anything else for a pickle (or a bare .npy).
            raise InputError(f"{where} is not {kind}")
        try:
            self._zip = zipfile.ZipFile(self.file)
        except (zipfile.BadZipFile, OSError) as error:
            raise InputError(f"{where} is not a readable zip archive: {error}") from None
        self._file_bytes = self.file.stat().st_size
        try:
            self.headers = self._check()
        except BaseException:
            self._zip.close()
            raise

    def __enter__(self) -> ArrayArchive:
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        error: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self._zip.close()

    @property
    def names(self) -> set[str]:
        """Every member's name, as stored."""
        return {info.filename for info in self._zip.infolist()}

    def read(self, name: str) -> np.ndarray:
        """The array ``name`` (without ``.npy``), decompressing only its declared bytes."""
        if name not in self.headers:
            raise FormatError(f"{self.where} has no member {name}.npy")
        try:
            with self._zip.open(f"{name}.npy") as stream:
                array = np.lib.format.read_array(
                    stream, allow_pickle=False, max_header_size=HEADER_BYTES
                )
        except (zipfile.BadZipFile, OSError, EOFError, ValueError, RuntimeError) as error:
            # BadZipFile: CRC mismatch; RuntimeError: encrypted; ValueError: short data.
            raise FormatError(f"{self.where}: member {name}.npy is damaged: {error}") from None
        return array

    def read_text(self, name: str) -> bytes:
        """A non-array member (a JSON header), at most ``text_bytes``."""
        info = self._info(name)
        if info.file_size > self.limits.text_bytes:
            raise FormatError(
                f"{self.where}: member {name} declares {size_text(info.file_size)}; dmt reads at "
                f"most {size_text(self.limits.text_bytes)} of text"
            )
        try:
            with self._zip.open(info) as stream:
                data = stream.read(self.limits.text_bytes + 1)
        except (zipfile.BadZipFile, OSError, EOFError, RuntimeError) as error:
            raise FormatError(f"{self.where}: member {name} is damaged: {error}") from None
        if len(data) > self.limits.text_bytes:
            raise FormatError(f"{self.where}: member {name} is larger than it declares")
        return data

    def _info(self, name: str) -> zipfile.ZipInfo:
        try:
            return self._zip.getinfo(name)
        except KeyError:
            raise FormatError(f"{self.where} has no member {name}") from None

    def _check(self) -> dict[str, ArrayHeader]:
        limits, infos = self.limits, self._zip.infolist()
        if len(infos) > limits.members:
            raise FormatError(
                f"{self.where} holds {len(infos)} members; dmt reads at most {limits.members}"
            )
        headers, total = {}, 0
        for info in infos:
            if not info.filename.endswith(".npy"):
                continue
            header = self._header(info)
            total += header.nbytes
            if total > limits.total_bytes:
                raise FormatError(
                    f"{self.where} declares {size_text(total)} of arrays or more; dmt reads at "
                    f"most {size_text(limits.total_bytes)}"
                )
            headers[header.name] = header
        return headers

    def _header(self, info: zipfile.ZipInfo) -> ArrayHeader:
        """Read and check one member's .npy header (decompressing only its first bytes)."""
        name, member = info.filename[: -len(".npy")], f"{self.where}: {info.filename}"
        try:
            with self._zip.open(info) as stream:
                version = np.lib.format.read_magic(stream)
                reader = (
                    np.lib.format.read_array_header_1_0
                    if version == (1, 0)
                    else np.lib.format.read_array_header_2_0
                )
                shape, _, dtype = reader(stream, max_header_size=HEADER_BYTES)
                offset = stream.tell()
        except (zipfile.BadZipFile, OSError, EOFError, ValueError, RuntimeError) as error:
            raise FormatError(f"{member} is not a readable .npy array: {error}") from None
        if dtype.hasobject:
            raise FormatError(
                f"{member} holds Python objects, which need unpickling; dmt never unpickles: "
                "save plain numeric arrays"
            )
        header = ArrayHeader(
            name, tuple(shape), dtype, int(np.prod(shape, dtype=object)) * dtype.itemsize
        )
        self._check_size(header, info, offset, member)
        return header

    def _check_size(
        self, header: ArrayHeader, info: zipfile.ZipInfo, offset: int, member: str
    ) -> None:
        limits = self.limits
        if header.nbytes > limits.array_bytes:
            raise FormatError(
                f"{member} declares {header.describe()}; dmt accepts at most "
                f"{size_text(limits.array_bytes)} per array"
            )
        if offset + header.nbytes != info.file_size:
            raise FormatError(
                f"{member} declares {header.describe()} but the archive holds "
                f"{size_text(max(0, info.file_size - offset))} for it: the file is truncated "
                "or inconsistent"
            )
        if info.compress_size > self._file_bytes:
            raise FormatError(
                f"{member} claims {size_text(info.compress_size)} of compressed data in a "
                f"{size_text(self._file_bytes)} file: the archive's directory is forged or damaged"
            )
        ratio = info.file_size / max(1, info.compress_size)
        if header.nbytes > limits.bomb_floor_bytes and ratio > limits.bomb_ratio:
            raise FormatError(
                f"{member} declares {header.describe()} in {size_text(info.compress_size)} "
                f"({ratio:.0f}:1); dmt refuses arrays over {size_text(limits.bomb_floor_bytes)} "
                f"that expand more than {limits.bomb_ratio:.0f}:1 (a decompression bomb?): "
                "save real data with numpy.savez"
            )


def write_member(
    archive: zipfile.ZipFile, name: str, data: str | bytes, compresslevel: int | None = None
) -> None:
    """Write one deflated member with a fixed timestamp (1980-01-01), so that the same content
    makes the same bytes (``.dmt`` files, ``.lottie`` containers)."""
    info = zipfile.ZipInfo(name, date_time=(1980, 1, 1, 0, 0, 0))
    info.compress_type = zipfile.ZIP_DEFLATED
    archive.writestr(info, data, compresslevel=compresslevel)


def read_arrays(
    file: str | os.PathLike[str],
    where: str,
    limits: ArchiveLimits = LIMITS,
    kind: str = "a zip archive (.npz)",
) -> dict[str, np.ndarray]:
    """Every ``.npy`` member of an ``.npz``, by name, after the checks of :class:`ArrayArchive`."""
    with ArrayArchive(file, where, limits, kind) as archive:
        return {name: archive.read(name) for name in archive.headers}
