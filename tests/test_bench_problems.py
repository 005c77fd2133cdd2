"""The benchmark's bottle grasps: sizes, block-sparse J, every limit active, feasible along the sequence,
and the overloaded (infeasible) step."""

from __future__ import annotations

import numpy as np
import pytest

from gfocli.analysis.feasibility import feasibility_margin
from gfocli.bench.problems import bottle_grasp, bottle_sequence, overloaded


@pytest.mark.parametrize("n", [6, 20])
def test_bottle_sequence_is_feasible_with_block_sparse_J(n: int) -> None:
    seq = bottle_sequence(n, 30, seed=n)
    p = seq[0]
    assert (p.n, p.N, p.n_active) == (n, 3 * n, 6 * n)
    assert np.all(np.isfinite(p.tau_L)) and np.all(np.isfinite(p.tau_H))
    for i in range(n):  # contact i moves with its own three joints only
        rows = p.J[3 * i : 3 * i + 3]
        assert set(np.flatnonzero(np.any(rows != 0, axis=0))) <= set(range(3 * i, 3 * i + 3))
    for q in seq[::10] + [seq[-1]]:
        assert np.array_equal(q.G, p.G) and np.array_equal(q.J, p.J) and np.array_equal(q.tau_H, p.tau_H)
        assert feasibility_margin(q).margin > 0
        np.testing.assert_allclose(np.linalg.norm(q.h_e[:3]), 0.6 * 9.81)
    # the load turns 1 mrad per step
    cos = seq[0].h_e[:3] @ seq[-1].h_e[:3] / np.linalg.norm(seq[0].h_e[:3]) ** 2
    assert np.arccos(np.clip(cos, -1, 1)) == pytest.approx(29e-3, rel=1e-6)


def test_overloaded_is_infeasible() -> None:
    p = bottle_sequence(6, 2)[0]
    bad = overloaded(p)
    assert feasibility_margin(bad).margin <= 0
    scale = bad.h_e[2] / p.h_e[2]
    assert scale > 1
    np.testing.assert_allclose(bad.h_e, scale * p.h_e)


def test_bottle_grasp_needs_two_hands() -> None:
    with pytest.raises(ValueError, match="even"):
        bottle_grasp(np.random.default_rng(0), 5)
