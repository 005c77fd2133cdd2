"""The HDF5 results file: one row per time step of a run (layout: ``docs/results.md``).

The package in the order data flows: :mod:`~gfocli.results.layout` (the schema, written down once),
:mod:`~gfocli.results.probe` (what a file on disk is), :mod:`~gfocli.results.lock` (the output policy and
the one-writer lock), :mod:`~gfocli.results.chunks` (deflate and disk reservations of the writer's blocks),
:mod:`~gfocli.results.writer`, :mod:`~gfocli.results.validate` (the checks at open),
:mod:`~gfocli.results.tables` (labelled data: xarray, pandas), :mod:`~gfocli.results.reader` and
:mod:`~gfocli.results.export` (the per-step table as CSV or Parquet).
"""

from __future__ import annotations

from .layout import (
    COMPONENTS,
    DIMENSIONS,
    GEOMETRY_DATASETS,
    HAND_DATASET,
    LAYOUT_VERSION,
    PROBLEM_DATASETS,
    REQUIRED_DATASETS,
    ROOT_ATTRIBUTES,
    STATIC_DATASETS,
    STEP_DATASETS,
    TIMING_ATTRIBUTES,
    WRENCH_AXES,
)
from .lock import OutputLock, check_output
from .probe import hdf5_end, hdf5_problem, results_file_problem
from .reader import ResultsFile, open_results
from .writer import ResultsWriter

__all__ = [
    "COMPONENTS", "DIMENSIONS", "GEOMETRY_DATASETS", "HAND_DATASET", "LAYOUT_VERSION", "PROBLEM_DATASETS",
    "REQUIRED_DATASETS", "ROOT_ATTRIBUTES", "STATIC_DATASETS", "STEP_DATASETS", "TIMING_ATTRIBUTES",
    "WRENCH_AXES", "OutputLock", "ResultsFile", "ResultsWriter", "check_output", "hdf5_end", "hdf5_problem",
    "open_results", "results_file_problem",
]
