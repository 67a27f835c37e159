"""Reading `.npz` archives that may be hostile: every member's header is read and checked
(a plain, non-object dtype; its declared size against the size the archive records and against
a byte budget) before any array is allocated or decompressed."""

from __future__ import annotations

import math
import struct
import zipfile
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import ResultError


#: What a damaged archive raises while it is read (a bad CRC, a broken deflate stream, …).
_UNREADABLE = (ValueError, OSError, EOFError, zipfile.BadZipFile, zlib.error, struct.error, NotImplementedError,
               RuntimeError)


@dataclass(frozen=True)
class Member:
    """One array of the archive, as its header declares it."""

    name: str
    shape: tuple[int, ...]
    dtype: np.dtype
    nbytes: int


def _header(archive: zipfile.ZipFile, info: zipfile.ZipInfo, path: str) -> Member:
    name = info.filename[:-4] if info.filename.endswith(".npy") else info.filename
    try:
        with archive.open(info) as f:
            version = np.lib.format.read_magic(f)
            if version == (1, 0):
                shape, fortran, dtype = np.lib.format.read_array_header_1_0(f, max_header_size=10000)
            elif version in ((2, 0), (3, 0)):
                shape, fortran, dtype = np.lib.format.read_array_header_2_0(f, max_header_size=10000)
            else:
                raise ValueError(f"unsupported .npy version {version}")
    except Exception as exc:  # noqa: BLE001 - numpy parses the header with ast/tokenize: anything may come
        raise ResultError(f"{path}: {name}: not a readable array ({_reason(exc)})") from None
    if dtype.hasobject or dtype.fields is not None or dtype.subdtype is not None:
        raise ResultError(f"{path}: {name}: dtype {dtype} is not a plain number, bool or string type")
    if any(not isinstance(s, int) or s < 0 for s in shape) or len(shape) > 8:
        raise ResultError(f"{path}: {name}: shape {shape} is not an array shape")
    nbytes = math.prod(shape) * dtype.itemsize
    # The archive's own record of the member's size bounds what the header may declare.
    if nbytes > info.file_size:
        raise ResultError(f"{path}: {name}: declares {nbytes:,} bytes of data but the archive holds "
                          f"{info.file_size:,}; the file is truncated or crafted")
    return Member(name, tuple(shape), dtype, nbytes)


def read_npz(path, budget_bytes: int, allowed: dict[str, tuple[str, ...]] | None = None,
             max_members: int = 10000, what: str = "result file") -> dict[str, np.ndarray]:
    """The arrays of the archive at `path`, after checking every header. `allowed` maps a member
    name (or a prefix ending in '*') to the dtype kinds it may have ('f', 'i', 'u', 'b', 'U');
    the declared sizes must add up to at most `budget_bytes`; `what` the file is, in messages."""
    path = str(path)
    where = Path(path)
    if where.exists() and not where.is_file():  # a pipe's open waits for a writer; /dev/zero never ends
        kind = "a folder" if where.is_dir() else "a device or a pipe"
        raise ResultError(f"{path}: is {kind}, not a {what}")
    try:
        archive = zipfile.ZipFile(path)
    except _UNREADABLE as exc:
        raise ResultError(f"{path}: not a readable {what} ({_reason(exc)})") from None
    with archive:
        infos = archive.infolist()
        if len(infos) > max_members:
            raise ResultError(f"{path}: holds {len(infos):,} arrays; a {what} has far fewer")
        members = [_header(archive, info, path) for info in infos]
        total = sum(m.nbytes for m in members)
        if total > budget_bytes:
            raise ResultError(f"{path}: its arrays declare {total:,} bytes, more than the {budget_bytes:,} this "
                              f"reader allows (half the free memory)")
        for m in members:
            kinds = _allowed(allowed, m.name)
            if kinds is not None and m.dtype.kind not in kinds:
                raise ResultError(f"{path}: {m.name}: dtype {m.dtype} where {_kinds_text(kinds)} is expected")
        arrays = {}
        for info, m in zip(infos, members):
            try:
                with archive.open(info) as f:
                    arrays[m.name] = np.lib.format.read_array(f, allow_pickle=False)
            except _UNREADABLE as exc:
                raise ResultError(f"{path}: {m.name}: cannot be read ({_reason(exc)})") from None
    return arrays


def _allowed(allowed, name):
    if allowed is None:
        return None
    if name in allowed:
        return allowed[name]
    for key, kinds in allowed.items():
        if key.endswith("*") and name.startswith(key[:-1]):
            return kinds
    return None


def _kinds_text(kinds) -> str:
    words = {"f": "a float", "i": "an integer", "u": "an unsigned integer", "b": "a bool", "U": "a string"}
    return " or ".join(words.get(k, k) for k in kinds)


def _reason(exc: BaseException) -> str:
    text = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    return text[:160]
