"""Batched reference previews (the trajectory node's) equal one preview per step, bit for bit."""
import numpy as np
import pytest

from quad_psmc.core.trajectories import TRAJECTORIES, make_trajectory


@pytest.mark.parametrize('kind', sorted(TRAJECTORIES))
@pytest.mark.parametrize('n, h', [(16, 0.05), (16, 0.01), (1, 0.01)])
def test_batched_previews_equal_single_previews(kind, n, h):
    tr = make_trajectory(kind)
    t0s = [k * 10_000_000 / 1_000_000_000 for k in range(0, 4000, 3)]   # the node's stamps, as seconds
    for t0, b in zip(t0s, tr.previews(t0s, n, h)):
        a = tr.preview(t0, n, h)
        for field in ('t', 'pos', 'vel', 'acc', 'yaw', 'yaw_rate'):
            assert np.array_equal(getattr(a, field), getattr(b, field)), (t0, field)
