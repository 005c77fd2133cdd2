"""Design studies: ``gfo sweep`` runs scenario variants on dask.distributed and tabulates them.

- :mod:`.spec`: the sweep file -> the variants (their ``--set`` overrides and stable names);
- :mod:`.runner`: the variants on a Dask cluster (a ``LocalCluster`` or an existing scheduler), resumable;
- :mod:`.table`: one summary row per variant from its results file; ``summary.csv`` / ``.parquet``.

The figures and the HTML page of a sweep folder are in :mod:`gfocli.report.sweep`.
"""

from __future__ import annotations

from .spec import SweepSpec, Variant, load_sweep

__all__ = ["SweepSpec", "Variant", "load_sweep"]
