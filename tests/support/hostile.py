"""Makers of hostile array archives, as an attacker would build them: declarations that promise
far more than the file holds, or headers that disagree with their data. Each writes only what
its bytes need (a bomb's zeros are deflated in chunks, never held whole)."""

from __future__ import annotations

import io
import zipfile
from pathlib import Path

import numpy as np


def npy_header(shape: tuple[int, ...], dtype: str = "<f4") -> bytes:
    """The bytes of an .npy version 1.0 header declaring ``shape`` and ``dtype``."""
    buffer = io.BytesIO()
    header = {"descr": dtype, "fortran_order": False, "shape": shape}
    np.lib.format.write_array_header_1_0(buffer, header)
    return buffer.getvalue()


def bomb(path: Path, name: str, shape: tuple[int, ...], others: dict[str, np.ndarray]) -> Path:
    """An .npz whose member ``name`` is ``shape`` float32 zeros, deflated (about 1000:1), beside
    small real ``others``: consistent in every declaration, only enormous."""
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as archive:
        with archive.open(f"{name}.npy", "w", force_zip64=True) as member:
            member.write(npy_header(shape))
            remaining = int(np.prod(shape)) * 4
            chunk = bytes(min(remaining, 2**24))
            while remaining:
                member.write(chunk[: min(remaining, len(chunk))])
                remaining -= min(remaining, len(chunk))
        for other, array in others.items():
            write_npy(archive, other, array)
    return path


def forged(path: Path, members: dict[str, bytes]) -> Path:
    """An .npz of raw member bytes (``name`` -> header + data), stored as given."""
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as archive:
        for name, data in members.items():
            archive.writestr(name, data)
    return path


def write_npy(archive: zipfile.ZipFile, name: str, array: np.ndarray) -> None:
    buffer = io.BytesIO()
    np.save(buffer, array, allow_pickle=False)
    archive.writestr(f"{name}.npy", buffer.getvalue())


def png_bomb(path: Path, width: int, height: int) -> Path:
    """A valid greyscale PNG of ``width`` x ``height`` black pixels, its rows deflated one by
    one (20000 x 20000 is about 400 KB on disk and 400 MB decoded)."""
    import struct
    import zlib

    def chunk(kind: bytes, data: bytes) -> bytes:
        body = kind + data
        return struct.pack(">I", len(data)) + body + struct.pack(">I", zlib.crc32(body))

    deflate = zlib.compressobj(9)
    row = bytes(width + 1)  # filter byte 0, then the row's pixels
    pixels = b"".join(deflate.compress(row) for _ in range(height)) + deflate.flush()
    header = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    path.write_bytes(
        b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", pixels) + chunk(b"IEND", b"")
    )
    return path
