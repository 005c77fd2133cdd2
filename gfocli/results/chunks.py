"""The writer's blocks on their way to the file: deflate (ISA-L, else zlib) of the compressed datasets'
chunks in the writer's worker thread, and the disk space reserved before HDF5 writes a block.

Compressed datasets are written with ``write_direct_chunk``: the bytes HDF5's filter pipeline would have
made (shuffle, then deflate, then the Fletcher-32 checksum), made here off the main thread, so that any
HDF5 reader decodes and verifies them.
"""

from __future__ import annotations

import errno
import os
import zlib
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..exceptions import ResultsFileError
from .probe import hdf5_end

CHUNK_BYTES = 4 << 20  # cap on a chunk's size [B], for large problems
GZIP_LEVEL = 1  # zlib's level 4 compresses J 2 % better at ~20 % more time (ISA-L has levels 0-3 only)

_isal_compress: Any = None
try:  # ISA-L's deflate: zlib streams as zlib's (any HDF5 reads them), five times faster at level 1
    from isal.isal_zlib import compress as _isal_compress
except ImportError:  # a platform without its wheel: the standard library's, the same format
    pass


def zlib_compress(data: Any, level: int) -> bytes:
    """A zlib stream of ``data`` at ``level``: by ISA-L (levels 0-3) when installed, else by zlib."""
    if _isal_compress is not None and level <= 3:
        return _isal_compress(data, level)
    return zlib.compress(data, level)


class Block:
    """Steps start..stop-1 on their way to the file: the rows of the uncompressed datasets, the chunks
    (dataset, offset, data) of the compressed ones and the future of their deflation, and the joint
    hands and weights flag as they were when the block was handed over."""

    def __init__(
        self, start: int, stop: int, submitted: float, joint_hands: NDArray[np.bool_], weights_constant: bool
    ):
        self.start, self.stop, self.submitted = start, stop, submitted
        self.joint_hands, self.weights_constant = joint_hands, weights_constant
        self.rows: dict[str, NDArray[Any]] = {}
        self.chunks: list[tuple[str, tuple[int, ...], NDArray[Any]]] = []
        self.future: Any = None


#: words summed at a time by :func:`fletcher32` (every partial sum stays below 2^57)
_FLETCHER_PIECE = 1 << 20
_INDEX = np.arange(_FLETCHER_PIECE, dtype=np.uint64)


def fletcher32(data: bytes) -> bytes:
    """The 4 bytes HDF5's Fletcher-32 filter appends to a chunk (``H5_checksum_fletcher32`` of
    H5checksum.c, stored little-endian by H5Zfletcher32.c): the data as 16-bit big-endian words (an odd
    last byte as the high byte of a word), ``sum1`` = the sum of the words and ``sum2`` = the sum of the
    running ``sum1``, each folded modulo 65535 (HDF5 folds every 360 words; a folded sum is 0 only for
    all-zero data, else in 1..65535); the value ``(sum2 << 16) | sum1``.

    Vectorised: over the k words w_i, ``sum2`` = sum over i of (k - i) w_i, summed a piece of 2^20 words
    at a time in uint64 (0.05 s for the 14 MB of deflated chunks of the n = 10 case study)."""
    if len(data) % 2:
        data = bytes(data) + b"\0"
    w = np.frombuffer(data, dtype=">u2").astype(np.uint64)
    k = w.size
    s1 = s2 = 0
    for o in range(0, k, _FLETCHER_PIECE):
        piece = w[o : o + _FLETCHER_PIECE]
        total = int(piece.sum())
        s1 += total
        s2 += (k - o) * total - int(np.dot(_INDEX[: piece.size], piece))
    if s1 == 0:  # all words zero (sum1 is 0 only then, and so is sum2)
        return bytes(4)
    s1, s2 = (s1 - 1) % 65535 + 1, (s2 - 1) % 65535 + 1
    return ((s2 << 16) | s1).to_bytes(4, "little")


def deflate(chunks: list[tuple[NDArray[Any], bool]], level: int) -> list[bytes]:
    """The bytes HDF5's filter pipeline of a compressed dataset stores for each chunk: with ``shuffle``
    the shuffle filter (the chunk's bytes regrouped by their place in an element), then the deflate
    filter (a zlib stream, by ISA-L when installed: 14.3 MB for the n = 10 case study's 98 MB of
    compressed datasets in 0.08 s, against zlib's 13.9 MB in 0.42 s), then the Fletcher-32 checksum of
    the deflated bytes (:func:`fletcher32`). Runs in the writer's worker thread; all three release the
    GIL (numpy's sums for the checksum)."""
    out = []
    for chunk, shuffle in chunks:
        if shuffle:
            chunk = np.ascontiguousarray(chunk.view(np.uint8).reshape(-1, chunk.dtype.itemsize).T)
        z = zlib_compress(chunk.data, level)
        out.append(z + fletcher32(z))
    return out


#: the errors of a disk without room; any other error of a reservation (a file system without
#: fallocate) only means the space cannot be reserved ahead: the run goes on without
_NO_ROOM = (errno.ENOSPC, errno.EFBIG, errno.EDQUOT)


def reserve(target: Path | int, offset: int, length: int) -> None:
    """``posix_fallocate`` on a path or an open descriptor; OSError only when there is no room."""
    fallocate = getattr(os, "posix_fallocate", None)
    if fallocate is None:  # not on this platform
        return
    fd = os.open(target, os.O_WRONLY) if isinstance(target, Path) else target
    try:
        fallocate(fd, offset, length)
    except OSError as err:
        if err.errno in _NO_ROOM:
            raise
    finally:
        if isinstance(target, Path):
            os.close(fd)


def probe_space(path: Path, nbytes: int, existed: bool) -> None:
    """Make sure the file's layout fits (full disk, file-size limit) before HDF5 writes it: HDF5 failing
    in the middle of its first writes can take the process down."""
    try:
        fd = os.open(path, os.O_WRONLY | os.O_CREAT, 0o644)
    except OSError as err:
        raise ResultsFileError(f"{path}: cannot create results file: {err.strerror or err}") from err
    try:
        reserve(fd, 0, nbytes)
    except OSError as err:
        os.close(fd)
        if not existed:
            path.unlink(missing_ok=True)
        raise ResultsFileError(
            f"{path}: cannot create results file: no room for it ({err.strerror or err}); saved 0 steps"
        ) from err
    os.close(fd)


def trim(path: Path) -> None:
    """Cut the space reserved past the end of the closed file
    (:meth:`gfocli.results.writer.ResultsWriter._reserve_space`)."""
    end = hdf5_end(path)
    try:
        if end is not None and path.stat().st_size > end:
            os.truncate(path, end)
    except OSError:  # the reserved tail is harmless
        pass


__all__ = [
    "CHUNK_BYTES", "GZIP_LEVEL", "Block", "deflate", "fletcher32", "probe_space", "reserve", "trim", "zlib_compress",
]
