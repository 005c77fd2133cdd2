"""CPU time per step of the batch API (``gfocli.solve_trajectory``) against the per-step path of ``gfo run``
(``SequenceSolver.solve``) and the online API (``GraspOptimizer.solve``), on the same steps of a case study.

Usage: python benchmarks/bench_trajectory.py [--scenario bottle-pouring-n10] [--steps 1000] [--repeats 7]
                                             [--json FILE]

The steps' problems are built once (``make_builder(...).problem(k)``) and stacked. Each repeat solves all
the steps by each path, from a fresh solver (the first step cold), in an order that rotates from repeat to
repeat, in one process: process CPU time around the whole pass, divided by the number of steps. Before the
timed repeats one untimed pass of each loads the kernels. The machine is shared: read the ratios (each
repeat's, then their median), not the absolute numbers.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

import gfocli
from gfocli.inputs import load_scenario, make_builder
from gfocli.solvers import SequenceSolver

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="bottle-pouring-n10")
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    scenario = load_scenario(SCENARIOS / f"{args.scenario}.yaml")
    builder = make_builder(scenario)
    ps = [builder.problem(k) for k in range(min(args.steps, builder.steps))]
    p0, T = ps[0], len(ps)
    settings = scenario.solver.updated(method="newton")
    stacked = {name: np.stack([getattr(p, name) for p in ps]) for name in ("G", "J", "h_e", "tau_e")}
    stacked["tau_lower"] = np.stack([p.tau_L for p in ps])
    stacked["tau_upper"] = np.stack([p.tau_H for p in ps])

    def batch() -> object:
        return gfocli.solve_trajectory(p0.contacts, **stacked, weights=p0.weights, settings=settings)

    def sequence() -> object:
        seq = SequenceSolver(settings)
        return [seq.solve(p) for p in ps]

    def online() -> object:
        # the limits of the first step for all (the case study's are constant; checked below)
        opt = gfocli.GraspOptimizer(p0.contacts, p0.tau_L, p0.tau_H, weights=p0.weights, settings=settings)
        return [opt.solve(p.G, p.J, p.h_e, p.tau_e) for p in ps]

    paths = {"solve_trajectory": batch, "SequenceSolver.solve": sequence, "GraspOptimizer.solve": online}
    assert all(np.array_equal(p.tau_L, p0.tau_L) and np.array_equal(p.tau_H, p0.tau_H) for p in ps)
    answers = {name: fn() for name, fn in paths.items()}  # untimed: loads the kernels
    res, seq = answers["solve_trajectory"], answers["SequenceSolver.solve"]
    same_status = bool(np.array_equal(res.status, [int(r.status) for r in seq]))
    forces = np.array([r.c for r in seq])
    max_diff = float(np.max(np.abs(res.forces - forces)) / np.max(np.abs(forces)))
    per_step: dict[str, list[float]] = {name: [] for name in paths}
    names = list(paths)
    for r in range(args.repeats):
        for name in names[r % 3:] + names[:r % 3]:  # each path first, second and third in turn
            t0 = time.process_time()
            paths[name]()
            per_step[name].append((time.process_time() - t0) / T * 1e6)
    ratios = [s / b for s, b in zip(per_step["SequenceSolver.solve"], per_step["solve_trajectory"], strict=True)]
    report = {
        "scenario": args.scenario, "steps": T, "repeats": args.repeats,
        "us_per_step_median": {name: float(np.median(v)) for name, v in per_step.items()},
        "us_per_step_range": {name: [float(min(v)), float(max(v))] for name, v in per_step.items()},
        "sequence_over_batch_median": float(np.median(ratios)),
        "sequence_over_batch_range": [float(min(ratios)), float(max(ratios))],
        "steps_by_the_per_step_path": int(res.per_step.sum()),
        "same_status": same_status, "max_relative_force_difference": max_diff,
    }
    for name in paths:
        lo, hi = report["us_per_step_range"][name]
        print(f"{name:24s} {report['us_per_step_median'][name]:7.2f} us/step  (range {lo:.2f}-{hi:.2f})")
    lo, hi = report["sequence_over_batch_range"]
    print(f"SequenceSolver / solve_trajectory: {report['sequence_over_batch_median']:.2f} (range {lo:.2f}-{hi:.2f}); "
          f"{report['steps_by_the_per_step_path']} of {T} steps by the per-step path; same status {same_status}, "
          f"max relative force difference {max_diff:.1e}")
    if args.json:
        args.json.write_text(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
