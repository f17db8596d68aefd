"""Each view's region holds everything its env draws, so a view centred on it shows it all."""
import numpy as np
import pytest
from gymnasium.envs.toy_text.frozen_lake import MAPS

from rl_msgs_py.view_codec import (encode_bandit_markers, encode_env_markers,
                                   encode_policy_markers)
from rl_viz.views import View, grid_size, grid_view


def points(msg):
    for m in msg.markers:
        if m.action != m.ADD:
            continue
        if m.points:
            yield from ((p.x, p.y) for p in m.points)
        else:
            p, s = m.pose.position, m.scale
            yield from ((p.x - s.x / 2, p.y - s.y / 2), (p.x + s.x / 2, p.y + s.y / 2))


def inside(view, msg):
    x0, y0, x1, y1 = view.region()
    return all(x0 <= x <= x1 and y0 <= y <= y1 for x, y in points(msg))


@pytest.mark.parametrize('map_name', ['4x4', '8x8'])
def test_a_grid_region_holds_the_policy_and_the_envs(map_name):
    rows = MAPS[map_name]
    view = grid_view('/demo', rows)
    n = len(rows) * len(rows[0])
    q = np.random.default_rng(0).random((n, 4))
    assert inside(view, encode_policy_markers(rows, q))
    assert inside(view, encode_env_markers(rows, np.arange(n)))
    assert view.centre() == (len(rows[0]) / 2, len(rows) / 2)


def test_a_bandit_region_holds_bars_of_estimates_in_0_1_and_their_labels():
    view = View('/bandit_demo', 'bandit', 10)
    estimates = np.linspace(0.0, 1.0, 10)
    assert inside(view, encode_bandit_markers(estimates, np.arange(10), estimates[::-1]))


def test_map_sizes_and_bad_views():
    assert grid_size('8x8') == (8, 8) and grid_size('3x5') == (3, 5)
    with pytest.raises(ValueError, match='absolute'):
        View('demo', 'grid', 4, 4)
    with pytest.raises(ValueError, match='kind'):
        View('/demo', 'maze', 4, 4)
