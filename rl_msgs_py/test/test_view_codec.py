"""The live view's messages: they survive CDR, and they describe the right cells."""
import gymnasium as gym
import numpy as np
import pytest
from gymnasium.envs.toy_text.frozen_lake import MAPS
from nav_msgs.msg import OccupancyGrid
from rclpy.serialization import deserialize_message, serialize_message
from visualization_msgs.msg import Marker, MarkerArray

from rl_msgs_py import contract, view_codec
from rl_msgs_py.view_codec import (BANDIT_BAR_LENGTH, cell_center, cell_of, decode_map,
                                   encode_bandit_markers, encode_env_markers, encode_map, encode_policy_markers,
                                   inspect_bandit_markers, inspect_env_markers,
                                   inspect_policy_markers)

LAKE_4X4 = tuple(MAPS['4x4'])   # SFFF / FHFH / FFFH / HFFG
LAKE_8X8 = tuple(MAPS['8x8'])
LEFT, DOWN, RIGHT, UP = range(4)


def cdr_round_trip(msg):
    return deserialize_message(serialize_message(msg), type(msg))


def grid_value(grid: OccupancyGrid, x: float, y: float) -> int:
    """The value of the grid cell under (x, y), as a viewer computes it from the grid info."""
    col = int((x - grid.info.origin.position.x) // grid.info.resolution)
    row = int((y - grid.info.origin.position.y) // grid.info.resolution)
    return grid.data[row * grid.info.width + col]


@pytest.mark.parametrize('rows', [LAKE_4X4, LAKE_8X8], ids=['4x4', '8x8'])
def test_map_grid_values_and_round_trip(rows):
    grid = cdr_round_trip(encode_map(rows))
    assert grid.header.frame_id == contract.FRAME_MAP == 'map'
    assert (grid.info.width, grid.info.height, grid.info.resolution) == (len(rows[0]),
                                                                         len(rows), 1.0)
    assert decode_map(grid) == rows
    values = contract.MAP_CELL_VALUES
    assert len({values[c] for c in 'SFHG'}) == 4 and values['F'] == 0 and values['H'] == 100
    for s, letter in enumerate(''.join(rows)):
        assert grid_value(grid, *cell_center(s, (len(rows), len(rows[0])))) == values[letter]


def test_map_is_drawn_with_gymnasium_row_0_at_the_top():
    grid = encode_map(LAKE_4X4)
    # The top-left cell (highest y, lowest x) is the start, the bottom-right one the goal.
    assert grid_value(grid, 0.5, 3.5) == contract.MAP_CELL_VALUES['S']
    assert grid_value(grid, 3.5, 0.5) == contract.MAP_CELL_VALUES['G']
    # The OccupancyGrid's first row (y = 0) is the map's last row, HFFG.
    assert list(grid.data[:4]) == [100, 0, 0, 50]
    assert cell_of(2.5, 0.5, (4, 4)) == 14 and cell_center(14, (4, 4)) == (2.5, 0.5)


def test_bad_maps_are_refused():
    with pytest.raises(ValueError, match='unknown map cells'):
        encode_map(('SFX', 'FFG'))
    with pytest.raises(ValueError, match='equal length'):
        encode_map(('SF', 'FFG'))


def test_env_markers_follow_gymnasium_states():
    env = gym.make('FrozenLake-v1', desc=list(LAKE_4X4), is_slippery=False)
    state, _ = env.reset(seed=0)
    for action in (RIGHT, RIGHT, DOWN):
        state, *_ = env.step(action)
    assert state == 6  # two right, one down from the top-left start: row 1, column 2
    msg = cdr_round_trip(encode_env_markers(LAKE_4X4, [state]))
    assert inspect_env_markers(msg, LAKE_4X4) == {6: 1}
    spheres = [m for m in msg.markers if m.ns == view_codec.NS_ENVS][0]
    # Column 2 from the left, row 1 from the top of the 4-row map.
    assert (spheres.points[0].x, spheres.points[0].y) == (2.5, 2.5)
    assert msg.markers[0].action == Marker.DELETEALL  # every message replaces the last
    assert all(m.header.frame_id == 'map' for m in msg.markers)


def test_env_markers_stay_small_at_4096_envs():
    states = np.random.default_rng(0).integers(0, 64, size=4096)
    msg = encode_env_markers(LAKE_8X8, states)
    counts = inspect_env_markers(cdr_round_trip(msg), LAKE_8X8)
    assert counts == {s: int(n) for s, n in enumerate(np.bincount(states, minlength=64)) if n}
    assert sum(counts.values()) == 4096
    # One sphere list plus a count per occupied cell: bounded by the map, not the envs.
    assert len(msg.markers) <= 2 + 64
    assert len(serialize_message(msg)) < 20_000


def test_env_markers_refuse_states_off_the_map():
    with pytest.raises(ValueError, match=r'\[0, 16\)'):
        encode_env_markers(LAKE_4X4, [3, 16])


def q_table_right_best(rows, value=1.0):
    q = np.zeros((len(rows) * len(rows[0]), 4))
    q[:, RIGHT] = value
    return q


def test_policy_arrow_of_state_14_points_from_its_cell_towards_the_goal():
    q = q_table_right_best(LAKE_4X4)
    msg = cdr_round_trip(encode_policy_markers(LAKE_4X4, q))
    arrow = [m for m in msg.markers if m.ns == view_codec.NS_GREEDY and m.id == 14][0]
    assert arrow.type == Marker.ARROW
    start, end = arrow.points
    assert cell_of(start.x, start.y, (4, 4)) == 14          # it starts in cell (3, 2)
    goal_x, goal_y = cell_center(15, (4, 4))
    assert end.x > start.x and end.y == start.y == goal_y   # and points right, at the goal
    assert abs(end.x - goal_x) < abs(start.x - goal_x)
    view = inspect_policy_markers(msg, LAKE_4X4)
    assert view.greedy[14] == RIGHT


def test_policy_markers_cover_the_non_terminal_cells():
    rng = np.random.default_rng(1)
    q = rng.normal(size=(64, 4))
    view = inspect_policy_markers(cdr_round_trip(encode_policy_markers(LAKE_8X8, q)), LAKE_8X8)
    non_terminal = {s for s, c in enumerate(''.join(LAKE_8X8)) if c in 'SF'}
    assert set(view.greedy) == set(view.values) == set(view.value_colors) == non_terminal
    for s in non_terminal:
        assert view.greedy[s] == int(np.argmax(q[s]))
        assert view.values[s] == pytest.approx(q[s].max(), abs=0.005)
    # The colour scale runs from the lowest V (dark blue) to the highest (yellow).
    low = min(non_terminal, key=lambda s: q[s].max())
    high = max(non_terminal, key=lambda s: q[s].max())
    assert view.value_colors[low][2] > view.value_colors[low][1]    # blue over green
    assert view.value_colors[high][0] > 0.9 and view.value_colors[high][2] < 0.2  # yellow


def test_policy_draws_no_arrow_where_nothing_is_preferred_yet():
    q = np.zeros((16, 4))
    q[0, DOWN] = 0.5
    view = inspect_policy_markers(encode_policy_markers(LAKE_4X4, q), LAKE_4X4)
    assert view.greedy == {0: DOWN}
    assert view.values[0] == 0.5 and view.values[1] == 0.0


def test_policy_follows_the_description_action_names():
    q = np.zeros((16, 2))
    q[0, 1] = 1.0  # the second action of this env is UP
    view = inspect_policy_markers(
        encode_policy_markers(LAKE_4X4, q, action_names=('DOWN', 'UP')), LAKE_4X4,
        action_names=('DOWN', 'UP'))
    assert view.greedy == {0: 1}


def test_policy_refuses_a_q_table_of_another_map():
    with pytest.raises(ValueError, match='does not fit a 4x4 map'):
        encode_policy_markers(LAKE_4X4, np.zeros((64, 4)))


def test_bandit_markers_round_trip():
    estimates, pulls, theta = [0.2, -0.4, 1.1], [10, 3, 87], [0.0, -0.5, 1.0]
    view = inspect_bandit_markers(cdr_round_trip(
        encode_bandit_markers(estimates, pulls, theta)))
    np.testing.assert_allclose(view.estimates, estimates)
    np.testing.assert_array_equal(view.pulls, pulls)
    np.testing.assert_allclose(view.true_values, theta)
    assert inspect_bandit_markers(encode_bandit_markers(estimates, pulls)).true_values is None


def test_bandit_bars_lie_in_the_map_plane():
    """A top-down view (RViz's TopDownOrtho, Foxglove's 2D camera) sees a bar's length: it runs
    along y, and the bars are flat."""
    msg = encode_bandit_markers([0.8, 0.2], [90, 10], [0.7, 0.3])
    bars = [m for m in msg.markers if m.ns == 'arm_estimate']
    assert [round(m.scale.y, 9) for m in bars] == [0.8 * BANDIT_BAR_LENGTH,
                                                   0.2 * BANDIT_BAR_LENGTH]
    assert all(m.scale.z <= 0.05 and abs(m.pose.position.z) <= 0.05 for m in bars)
    # Each bar stands on y = 0, its own column x in [k, k + 1].
    assert all(abs(m.pose.position.y - m.scale.y / 2) < 1e-9 and k < m.pose.position.x < k + 1
               for k, m in enumerate(bars))


def test_bandit_markers_refuse_mismatched_arms():
    with pytest.raises(ValueError, match='2 pull counts for 3 arms'):
        encode_bandit_markers([0.1, 0.2, 0.3], [1, 2])


def test_messages_carry_the_stamp_given():
    from builtin_interfaces.msg import Time
    stamp = Time(sec=12, nanosec=34)
    assert encode_map(LAKE_4X4, stamp).header.stamp == stamp
    msg: MarkerArray = encode_policy_markers(LAKE_4X4, q_table_right_best(LAKE_4X4), stamp)
    assert all(m.header.stamp == stamp for m in msg.markers)
