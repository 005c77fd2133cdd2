"""The variants of a sweep on dask.distributed: a ``LocalCluster`` sized to the machine, or an existing
scheduler (``tcp://host:8786``) whose workers have gfocli installed and see the same files.

Each variant is one ``gfo run`` (:func:`gfocli.run.run`, in a worker) into ``DIR/<name>.h5``. Before
anything is submitted, every variant's scenario is validated here: an invalid one is a row with its error.
A complete results file of the same effective scenario is skipped (the sweep is resumable); a file of a
different variant, or a file that is not a gfocli results file, is never overwritten (the variant is a
failed row saying so); a partial file of the same variant (an interrupted run) is run again. A variant
whose run fails keeps its completed steps in its partial file, and its row counts them (``steps``).
``DIR/summary.csv`` is rewritten after every finished variant, so an interrupted sweep keeps every row.
"""

from __future__ import annotations

import logging
import math
import os
import time
import uuid
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from ..exceptions import GfoError
from ..interrupts import interruptible
from ..results.probe import open_read
from ..scenario import Override, format_value
from ..text import install_hint, one_line
from .spec import SweepSpec, Variant
from .table import SUMMARY_CSV, SUMMARY_PARQUET, columns, metrics, read_csv, write_csv, write_parquet

#: the optional extra that brings dask.distributed and pyarrow
EXTRA = "gfocli[sweep]"

RowCallback = Callable[[dict[str, Any]], None]

#: how long to wait for an existing scheduler to answer
CONNECT_TIMEOUT = "20s"


@dataclass
class SweepOutcome:
    """What :func:`run_sweep` did.

    Args:
        rows: one per variant, in sweep order (see :mod:`gfocli.sweep.table`).
        summary_csv, summary_parquet: the tables written (parquet None without pyarrow).
        dashboard: the Dask dashboard's address, or "" when there is none.
        workers: number of Dask workers used (0 when nothing had to run).
        interrupted: Ctrl-C / SIGTERM stopped the sweep; the finished variants are kept.
    """

    rows: list[dict[str, Any]]
    summary_csv: Path
    summary_parquet: Path | None
    dashboard: str = ""
    workers: int = 0
    interrupted: bool = False
    counts: dict[str, int] = field(default_factory=dict)

    @property
    def all_complete(self) -> bool:
        """Every variant has a complete results file (ran or skipped)."""
        return not self.interrupted and all(r["state"] in ("ran", "skipped") for r in self.rows)


def import_distributed() -> Any:
    """``dask.distributed``, or a GfoError naming the extra to install."""
    try:
        import dask.distributed as dd
    except ImportError as err:
        raise GfoError(f"gfo sweep needs dask.distributed: {install_hint('sweep')} ({err})") from None
    return dd


# -- one variant (runs in a Dask worker) -------------------------------------------------------------------
def run_variant(scenario: str, overrides: tuple[Override, ...], output: str, name: str) -> dict[str, Any]:
    """Run one variant into ``output`` and return its summary row (never raises for a failed run)."""
    from .. import inputs
    from .. import run as run_loop

    t0 = time.perf_counter()
    row: dict[str, Any] = {"variant": name}
    text = None
    try:
        sc = inputs.load_scenario(scenario, overrides)
        text = sc.text
        settings = inputs.solver_settings(sc, workers=1)  # a Dask worker process cannot start more
        stats = run_loop.run(sc, settings, run_loop.RunOptions(output=Path(output)))
        row.update(metrics(output))
        row["state"] = "interrupted" if stats.interrupted else "ran"
        row["wall_time_s"] = stats.wall_time
    except GfoError as err:
        row.update(_completed_steps(output, text))
        row.update(state="failed", error=one_line(err), wall_time_s=time.perf_counter() - t0)
    except Exception as err:  # a worker must return a row, whatever happened
        row.update(_completed_steps(output, text))
        row.update(state="failed", error=f"internal error: {type(err).__name__}: {one_line(err)}",
                   wall_time_s=time.perf_counter() - t0)
    return row


def _completed_steps(output: str, scenario_text: str | None) -> dict[str, Any]:
    """The metric columns of the partial file a failed run of this variant left (its completed steps are
    kept there, ``complete`` false), or nothing when it left none of its own."""
    if scenario_text is None or existing(Path(output), scenario_text) != "partial":
        return {}
    try:
        return metrics(output)
    except Exception:  # the file is kept; its numbers are not worth a second failure
        return {}


# -- what is already there ---------------------------------------------------------------------------------
def recorded_wall_time(path: Path) -> float | None:
    """The wall time [s] a results file's run recorded (root attribute ``time_wall``); None when it has
    none (a file written without the timing, or whose writer was killed)."""
    from ..results import open_results

    try:
        with open_results(path) as r:
            wall = float(r.attrs.get("time_wall", math.nan))
    except (GfoError, OSError, TypeError, ValueError):
        return None
    return wall if math.isfinite(wall) and wall > 0 else None


def existing(path: Path, scenario_text: str) -> str:
    """``missing``, ``complete`` (a complete results file of this effective scenario), ``partial`` (an
    incomplete one of this scenario), ``other`` (a results file of another scenario) or ``foreign`` (a file
    that is not a gfocli results file)."""
    if not path.exists():
        return "missing"
    try:
        import h5py

        f, _ = open_read(h5py, path)  # a writer killed outright leaves its SWMR flag: a SWMR reader
        with f:
            text = f.attrs.get("scenario_yaml")
            complete = bool(f.attrs.get("complete", False))
    except Exception:  # not HDF5, truncated, unreadable: not ours to replace
        return "foreign"
    if text is None:
        return "foreign"
    if isinstance(text, bytes):
        text = text.decode()
    if not _same_scenario(str(text), scenario_text):
        return "other"
    return "complete" if complete else "partial"


def _same_scenario(a: str, b: str) -> bool:
    """The same YAML tree (comments, the override header and layout aside)."""
    try:
        return bool(yaml.safe_load(a) == yaml.safe_load(b))
    except yaml.YAMLError:
        return a == b


# -- the sweep ---------------------------------------------------------------------------------------------
def _base_row(v: Variant, out_dir: Path) -> dict[str, Any]:
    row: dict[str, Any] = {"variant": v.name, "results": f"{v.name}.h5"}
    for k, value in v.values.items():
        row[k] = value if isinstance(value, int | float) and not isinstance(value, bool) else format_value(value)
    return row


def cluster_size(workers: int | None) -> int:
    """Workers of a LocalCluster: ``workers``, or the CPUs this process may use."""
    if workers is not None:
        return workers
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def run_sweep(
    spec: SweepSpec,
    out_dir: Path | None = None,
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    on_start: Callable[[int], None] | None = None,
    on_row: RowCallback | None = None,
    on_cluster: Callable[[str, int], None] | None = None,
) -> SweepOutcome:
    """Run every variant of ``spec`` that has no complete results file in ``out_dir``.

    Args:
        spec: the sweep; out_dir: its folder (default :attr:`SweepSpec.default_output`).
        scheduler: address of an existing Dask scheduler; None starts a LocalCluster.
        workers: LocalCluster size (default: one process per CPU, one thread each).
        on_start: called with the number of variants to run, before the first is submitted.
        on_row: called with each finished variant's row (progress display).
        on_cluster: called with the dashboard address ("" if none) and the number of workers.

    Ctrl-C or SIGTERM stops the sweep (``SweepOutcome.interrupted``): the finished variants and their rows
    are kept, a second signal is ignored until the summary is written.
    """
    out = Path(out_dir) if out_dir is not None else spec.default_output
    if out.exists() and not out.is_dir():
        raise GfoError(f"{out}: exists and is not a folder")
    out.mkdir(parents=True, exist_ok=True)
    from .. import inputs

    previous = {str(r.get("variant")): r for r in read_csv(out / SUMMARY_CSV)}
    rows: dict[str, dict[str, Any]] = {}
    todo: list[tuple[Variant, Path]] = []
    for v in spec.variants:
        row = _base_row(v, out)
        path = out / f"{v.name}.h5"
        try:
            sc = inputs.load_scenario(spec.scenario, v.overrides)
        except GfoError as err:
            rows[v.name] = row | {"state": "invalid", "results": "", "error": one_line(err)}
            continue
        state = existing(path, sc.text)
        if state == "complete":
            old = previous.get(v.name, {})
            done = row | metrics(path) | {"state": "skipped"}
            # as measured when it ran: the earlier summary's row, else what the file recorded (time_wall,
            # taken just before it was closed) when that row is gone
            wall = old.get("wall_time_s")
            if wall is None:
                wall = recorded_wall_time(path)
            if wall is not None:
                done["wall_time_s"] = wall
            rows[v.name] = done
        elif state in ("other", "foreign"):
            what = "results of a different scenario" if state == "other" else "not a gfocli results file"
            rows[v.name] = row | {"state": "failed", "error": f"{path} exists and holds {what}; not overwritten "
                                                               "(move it away, or use another -o)"}
        else:
            todo.append((v, path))

    def ordered() -> list[dict[str, Any]]:
        return [rows.get(v.name) or (_base_row(v, out) | {"state": "pending"}) for v in spec.variants]

    def save() -> None:
        table = ordered()
        write_csv(out / SUMMARY_CSV, table, columns(spec.keys, table))

    save()
    outcome = SweepOutcome([], out / SUMMARY_CSV, None)
    # SIGINT and SIGTERM stop the variants once (gfocli.interrupts); the summary is then written whole
    with interruptible():
        if todo:
            outcome.dashboard, outcome.workers, outcome.interrupted = _run_on_dask(
                spec, todo, rows, scheduler, workers, on_start, on_row, on_cluster, save, out
            )
        final = ordered()
        save()
        outcome.rows = final
        outcome.summary_parquet = write_parquet(out / SUMMARY_PARQUET, final, columns(spec.keys, final))
    counts: dict[str, int] = {}
    for r in final:
        counts[r["state"]] = counts.get(r["state"], 0) + 1
    outcome.counts = counts
    return outcome


def _run_on_dask(
    spec: SweepSpec,
    todo: list[tuple[Variant, Path]],
    rows: dict[str, dict[str, Any]],
    scheduler: str | None,
    workers: int | None,
    on_start: Callable[[int], None] | None,
    on_row: RowCallback | None,
    on_cluster: Callable[[str, int], None] | None,
    save: Callable[[], None],
    out: Path,
) -> tuple[str, int, bool]:
    dd = import_distributed()
    cluster = None
    dashboard_address: str | None = None
    interrupted = False
    futures: list[Any] = []
    try:
        if scheduler is None:
            n = min(cluster_size(workers), len(todo))
            try:
                import bokeh  # noqa: F401 -- the dashboard needs it
                dashboard_address = "127.0.0.1:0"
            except ImportError:
                dashboard_address = None
            # a free port for the scheduler's HTTP server (and dashboard): 8787 may be taken
            cluster = dd.LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                      dashboard_address="127.0.0.1:0", silence_logs=logging.ERROR)
            client = dd.Client(cluster)
        else:
            try:
                client = dd.Client(scheduler, timeout=CONNECT_TIMEOUT)
            except (OSError, TimeoutError) as err:
                raise GfoError(f"cannot reach the Dask scheduler at {scheduler}: {one_line(err)}") from None
        try:
            info = client.scheduler_info()
            n_workers = len(info.get("workers", {}))
            dashboard = ""
            if scheduler is not None or dashboard_address is not None:
                try:
                    dashboard = str(client.dashboard_link) if dashboard_address_of(client) else ""
                except Exception:  # no dashboard service
                    dashboard = ""
            if on_cluster is not None:
                on_cluster(dashboard, n_workers)
            if on_start is not None:
                on_start(len(todo))
            token = uuid.uuid4().hex[:8]
            scenario = str(Path(spec.scenario).resolve())
            by_key = {}
            for v, path in todo:
                fut = client.submit(run_variant, scenario, v.overrides, str(path.resolve()), v.name,
                                    key=f"gfo-variant-{v.name}-{token}", pure=False)
                futures.append(fut)
                by_key[fut.key] = v
            for fut in dd.as_completed(futures):
                v = by_key[fut.key]
                try:
                    result = fut.result()
                except Exception as err:  # the worker died, or the task could not be run
                    result = {"variant": v.name, "state": "failed",
                              "error": f"the Dask task failed: {type(err).__name__}: {one_line(err)}"}
                rows[v.name] = _base_row(v, out) | result
                save()
                if on_row is not None:
                    on_row(rows[v.name])
        except KeyboardInterrupt:
            interrupted = True
            for fut in futures:
                fut.cancel()
        finally:
            client.close()
        return dashboard, n_workers, interrupted
    except KeyboardInterrupt:
        return "", 0, True
    finally:
        if cluster is not None:
            try:
                cluster.close()
            except Exception:  # closing a cluster after an interrupt may complain; the rows are saved
                pass


def dashboard_address_of(client: Any) -> bool:
    """Whether the scheduler serves a dashboard."""
    try:
        return "dashboard" in client.scheduler_info().get("services", {})
    except Exception:
        return False


__all__ = [
    "EXTRA", "SweepOutcome", "cluster_size", "existing", "import_distributed", "recorded_wall_time", "run_sweep",
    "run_variant",
]
