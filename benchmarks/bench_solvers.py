"""Per-step solve time of gfocli's solvers on random bottle-like grasps, against cvxpy + Clarabel.

Usage: python benchmarks/bench_solvers.py [--grasps K] [--steps S] [--json FILE]

For n = 6 and n = 10 contacts on a cylinder (two hands: thumbs opposing fingers), N = 30 hand joints with
block-sparse J (each contact moved by its own finger's joints), every torque constraint active:
- cold: K random grasps, each solved from scratch (initial point + optimisation);
- warm: a sequence of S steps of one grasp whose load turns slowly (as a bottle does when poured), each
  step warm-started from the previous one, as ``gfo run`` does.
The baseline is cvxpy + Clarabel on the same problems (the tr_inv / inv_pos formulation of eq. 18),
timed in the same run: its wall time (cvxpy's compilation included) and Clarabel's own solve time
(``clarabel-only``, the baseline of the ratio column: median time over Clarabel's median).
``gfo bench solvers`` measures gfocli's own ``--solver clarabel`` (the SOCP form through Clarabel's API)
beside newton and gradient-flow, interleaved on the same steps, with N = 3n up to n = 80.
The machine is shared: read the ratios, not the absolute numbers.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from reference import reference_optimum  # noqa: E402

from gfocli.bench.problems import bottle_grasp as _bottle_grasp  # noqa: E402
from gfocli.model.problem import GraspProblem  # noqa: E402
from gfocli.solvers import SolverSettings, solve  # noqa: E402

SOLVERS = {
    "newton": SolverSettings(method="newton"),
    "flow-euler": SolverSettings(method="gradient-flow", step_rule="euler", max_iter=20000),
    "flow-dikin": SolverSettings(method="gradient-flow", step_rule="dikin", max_iter=20000),
}


def bottle_grasp(rng: np.random.Generator, n: int, N: int = 30, load_angle: float = 0.0) -> GraspProblem:
    """n contacts on a cylinder, N = 30 joints (:func:`gfocli.bench.problems.bottle_grasp`)."""
    return _bottle_grasp(rng, n, N, angles=(load_angle,))


def timed_reference(problem: GraspProblem) -> tuple[float, float]:
    """Wall time of cvxpy + Clarabel (compilation included) and Clarabel's own solve time [s]."""
    stats: dict = {}
    t0 = time.perf_counter()
    reference_optimum(problem, stats)
    return time.perf_counter() - t0, float(stats.get("solve_time") or float("nan"))


def stats(values: list[float]) -> dict[str, float]:
    a = np.asarray(values, dtype=float)
    return {"median": float(np.median(a)), "p90": float(np.percentile(a, 90)), "max": float(a.max())}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grasps", type=int, default=10)
    ap.add_argument("--steps", type=int, default=50)
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    rows = []
    for n in (6, 10):
        rng = np.random.default_rng(n)
        cold = [bottle_grasp(rng, n) for _ in range(args.grasps)]
        seq_rng = np.random.default_rng(100 + n)
        base_seed = int(seq_rng.integers(2**31))
        angle = np.deg2rad(135.0)
        warm_seq = [
            bottle_grasp(np.random.default_rng(base_seed), n, load_angle=angle * k / max(args.steps - 1, 1))
            for k in range(args.steps)
        ]
        for mode, probs in (("cold", cold), ("warm", warm_seq)):
            ref = [timed_reference(p) for p in probs]
            for solver, times in (("cvxpy+clarabel", [r[0] for r in ref]), ("clarabel-only", [r[1] for r in ref])):
                rows.append({"n": n, "solver": solver, "mode": mode, **_ms(times), "iters": None})
        for name, settings in SOLVERS.items():
            times, iters, bad = [], [], 0
            for p in cold:
                r = solve(p, settings)
                times.append(r.solve_time)
                iters.append(r.iterations_initial + r.iterations)
                bad += not r.ok
            rows.append(_row(n, name, "cold", times, iters, bad))
            times, iters, bad, prev = [], [], 0, None
            for p in warm_seq:
                r = solve(p, settings, c_start=prev)
                prev = r.c if r.feasible else None
                times.append(r.solve_time)
                iters.append(r.iterations_initial + r.iterations)
                bad += not r.ok
            rows.append(_row(n, name, "warm", times, iters, bad))
    base = {(r["n"], r["mode"]): r["median_ms"] for r in rows if r["solver"] == "clarabel-only"}
    print(f"{'n':>3} {'solver':<16} {'mode':<5} {'median ms':>10} {'p90 ms':>9} {'x clarabel':>10} "
          f"{'iters med':>9} {'iters p90':>9} {'not opt':>7}")
    for r in rows:
        it = r["iters"] or {}
        ratio = r["median_ms"] / base[(r["n"], r["mode"])]
        print(
            f"{r['n']:>3} {r['solver']:<16} {r['mode']:<5} {r['median_ms']:>10.3f} {r['p90_ms']:>9.3f} {ratio:>10.3f} "
            f"{it.get('median', float('nan')):>9.0f} {it.get('p90', float('nan')):>9.0f} {r.get('not_optimal', 0):>7}"
        )
    if args.json:
        args.json.write_text(json.dumps(rows, indent=2))


def _row(n: int, solver: str, mode: str, times: list[float], iters: list[int], bad: int) -> dict:
    return {"n": n, "solver": solver, "mode": mode, **_ms(times), "iters": stats(iters), "not_optimal": bad}


def _ms(times: list[float]) -> dict[str, float]:
    s = stats(times)
    return {"median_ms": 1e3 * s["median"], "p90_ms": 1e3 * s["p90"]}


if __name__ == "__main__":
    main()
