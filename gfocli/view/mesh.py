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
        keys = np.floor((v - lo) / size).astype(np.int64)
        _, inverse = np.unique(keys, axis=0, return_inverse=True)
        inverse = inverse.reshape(-1)
        nf = inverse[f]
        keep = (nf[:, 0] != nf[:, 1]) & (nf[:, 1] != nf[:, 2]) & (nf[:, 0] != nf[:, 2])
        nf = nf[keep]
        nf = np.unique(np.sort(nf, axis=1), axis=0, return_index=True)[1]
        if len(nf) <= max_faces:
            break
        cells = int(cells * 0.8)
    faces_new = inverse[f][keep][np.sort(nf)]
    # each cluster's vertex: the mean of its members
    counts = np.bincount(inverse, minlength=inverse.max() + 1).astype(float)
    merged = np.stack([np.bincount(inverse, weights=v[:, i]) for i in range(3)], axis=1) / counts[:, None]
    used, remap = np.unique(faces_new, return_inverse=True)
    return merged[used], remap.reshape(-1, 3)
