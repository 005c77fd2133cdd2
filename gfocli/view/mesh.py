"""Mesh decimation by vertex clustering (no dependency; enough for a visual at screen size)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


def decimate(
    vertices: Array, faces: NDArray[np.integer], max_faces: int
) -> tuple[Array, NDArray[np.int64]]:
    """At most ``max_faces`` triangles: vertices are merged on a grid over the bounding box, coarser until
    the mesh is small enough, and collapsed triangles dropped. A mesh already small is returned as is.

    Returns:
        (vertices (V', 3), faces (F', 3)) with F' <= max_faces.
    """
    v = np.asarray(vertices, dtype=float)
    f = np.asarray(faces, dtype=np.int64)
    if len(f) <= max_faces:
        return v, f
    lo, hi = v.min(axis=0), v.max(axis=0)
    extent = float(np.max(hi - lo)) or 1.0
    cells = 256
    while cells >= 2:
        size = extent / cells
        keys = np.floor((v - lo) / size).astype(np.int64)  # each in 0..cells
        _, inverse = np.unique(_row_keys(keys, int(keys.max()) + 1), return_inverse=True)
        inverse = inverse.reshape(-1)
        nf = inverse[f]
        keep = (nf[:, 0] != nf[:, 1]) & (nf[:, 1] != nf[:, 2]) & (nf[:, 0] != nf[:, 2])
        nf = nf[keep]
        nf = np.unique(_row_keys(np.sort(nf, axis=1), int(inverse.max()) + 1), return_index=True)[1]
        if len(nf) <= max_faces:
            break
        cells = int(cells * 0.8)
    faces_new = inverse[f][keep][np.sort(nf)]
    # each cluster's vertex: the mean of its members
    counts = np.bincount(inverse, minlength=inverse.max() + 1).astype(float)
    merged = np.stack([np.bincount(inverse, weights=v[:, i]) for i in range(3)], axis=1) / counts[:, None]
    used, remap = np.unique(faces_new, return_inverse=True)
    return merged[used], remap.reshape(-1, 3)


def _row_keys(rows: NDArray[np.int64], base: int) -> NDArray[np.int64] | NDArray[np.void]:
    """One key per row of three integers in ``0..base-1``, equal exactly when the rows are: one int64 in
    the rows' lexicographic order when ``base**3`` fits (np.unique of those is a flat sort, about ten
    times faster than ``np.unique(rows, axis=0)``, with the same inverse), else the rows as opaque records
    (unordered: used only for the faces' first occurrences, which do not depend on the order)."""
    if base**3 < 2**62:
        return (rows[:, 0] * base + rows[:, 1]) * base + rows[:, 2]
    rows = np.ascontiguousarray(rows)
    return rows.view(np.dtype((np.void, rows.dtype.itemsize * 3))).reshape(-1)
