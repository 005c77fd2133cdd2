"""What a file on disk is, before HDF5 opens it: the superblock probe (an HDF5 file? a complete one?) and
whether a file is a gfocli results file that a new run may replace.

A SWMR open of a truncated file does not return, so both the reader and the writer's output policy ask
here first.
"""

from __future__ import annotations

import os
import struct
from pathlib import Path
from typing import Any

from ..text import one_line

#: the 8-byte signature every HDF5 file starts with (at offset 0, or 512, 1024, ... after a user block)
HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"


def _superblock_end(path: str | Path) -> tuple[int, int | None] | str:
    """(file size, end-of-file address from the superblock, or None when unknown) [B], or why the file
    is not HDF5."""
    try:
        with open(path, "rb") as fh:
            size = os.fstat(fh.fileno()).st_size
            offset = 0
            while offset + 8 <= size:
                fh.seek(offset)
                head = fh.read(96)
                if head[:8] == HDF5_SIGNATURE:
                    break
                offset = 512 if offset == 0 else 2 * offset
            else:
                return "not an HDF5 file"
    except OSError as err:
        return f"cannot read it ({err.strerror or err})"
    version = head[8] if len(head) > 8 else -1
    try:
        if version in (0, 1):
            size_o = head[13]
            at_base = 24 if version == 0 else 28  # then: base, free-space, end-of-file addresses
        elif version in (2, 3):
            size_o = head[9]
            at_base = 12  # then: base, superblock-extension, end-of-file addresses
        else:
            return size, None  # a future superblock: let HDF5 judge
        fmt = {2: "<H", 4: "<I", 8: "<Q"}[size_o]
        base = struct.unpack_from(fmt, head, at_base)[0]
        eof = struct.unpack_from(fmt, head, at_base + 2 * size_o)[0]
    except (KeyError, struct.error, IndexError):
        return "not a complete HDF5 file (its superblock is cut short)"
    if eof == (1 << (8 * size_o)) - 1:  # undefined address
        return size, None
    return size, offset + base + eof if base == 0 else base + eof


def is_hdf5(path: str | Path) -> bool:
    """Whether ``path`` starts like an HDF5 file: the signature at offset 0, or after a user block (512,
    1024, 2048, ... bytes). Reads at most a few 8-byte heads; OSError when the file cannot be read."""
    with open(path, "rb") as fh:
        size = os.fstat(fh.fileno()).st_size
        offset = 0
        while offset + 8 <= size:
            fh.seek(offset)
            if fh.read(8) == HDF5_SIGNATURE:
                return True
            offset = 512 if offset == 0 else 2 * offset
    return False


def hdf5_end(path: str | Path) -> int | None:
    """Where an HDF5 file ends according to its superblock [B] (None when not known)."""
    found = _superblock_end(path)
    return None if isinstance(found, str) else found[1]


def hdf5_problem(path: str | Path) -> str | None:
    """Why ``path`` is not a complete HDF5 file (``"not an HDF5 file"``, ``"truncated: ..."``), or None.

    Reads the superblock only: its end-of-file address is compared with the file's size, so that a
    truncated copy is recognised before HDF5 opens it (a SWMR open of a truncated file does not return).
    """
    found = _superblock_end(path)
    if isinstance(found, str):
        return found
    size, end = found
    if end is not None and size < end:
        return f"not a complete HDF5 file (truncated: {size} of {end} bytes)"
    return None


def results_file_problem(path: str | Path) -> str | None:
    """Why an existing file may not be replaced by a results file, or None when it is an earlier gfocli
    results file (which a new run replaces)."""
    import h5py

    p = Path(path)
    if not p.is_file():
        return "is not a regular file"
    why = hdf5_problem(p)
    if why is not None:
        return f"is not a gfocli results file ({why})"
    try:
        f, _ = open_read(h5py, p)
        with f:
            ok = "gfocli_version" in f.attrs and "steps_done" in f.attrs
    except (OSError, ValueError, KeyError) as err:
        return f"is not a readable gfocli results file ({one_line(err)})"
    return None if ok else "is an HDF5 file but not a gfocli results file (no 'gfocli_version' attribute)"


def open_read(h5py: Any, path: str | Path) -> tuple[Any, bool]:
    """The HDF5 file at ``path`` opened read-only, and whether as a SWMR reader (h5py's errors as raised).

    A file whose writer is running or was killed keeps its SWMR-writer flag: it is opened as a SWMR
    reader. A file a writer of this process has open (without HDF5's file lock,
    :func:`gfocli.results.lock.create_hdf5`) is opened without it too, as HDF5 requires.
    """
    kwargs: dict[str, Any] = {}
    while True:
        try:
            return h5py.File(path, "r", **kwargs), False
        except OSError as err:
            if "locking flag values don't match" in str(err) and not kwargs:
                kwargs = {"locking": False}
                continue
            if "already open for write" not in str(err):
                raise
        return h5py.File(path, "r", swmr=True, **kwargs), True


__all__ = ["HDF5_SIGNATURE", "hdf5_end", "hdf5_problem", "is_hdf5", "open_read", "results_file_problem"]
