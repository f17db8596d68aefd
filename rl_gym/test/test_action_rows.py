"""The client's checks before an action is sent, and the observations it hands back: the
Discrete shortcut (every toy env's step) gives what the general space path gives."""
import numpy as np
import pytest

from rl_gym.envs import action_rows
from rl_msgs_py import spaces

DISCRETE = {'type': 'Discrete', 'n': 4, 'start': 1}


@pytest.mark.parametrize('actions, num', [
    (np.array([1, 4, 2]), 3), (np.int64(3), None), (2, None), (np.array([1], np.int32), 1)])
def test_whole_actions_in_range_are_the_rows_of_the_general_path(actions, num):
    rows = action_rows(DISCRETE, actions, num)
    general = spaces.flatten(DISCRETE, actions, num).reshape(num or 1, 1)
    assert rows.shape == general.shape and np.array_equal(rows, general)
    assert spaces.contains(DISCRETE, rows).all()


@pytest.mark.parametrize('actions, num', [
    (np.array([0, 1, 2]), 3), (np.array([1, 5]), 2), (np.array([1.5]), 1), (5, None),
    (np.array([1, 2]), 3)])
def test_actions_outside_the_space_or_of_the_wrong_shape_are_refused(actions, num):
    with pytest.raises(ValueError, match='not sent'):
        action_rows(DISCRETE, actions, num)


def test_a_discrete_observation_unflattens_to_int64_values():
    rows = np.array([[3.0], [1.0]])
    batched = spaces.unflatten(DISCRETE, rows, batched=True)
    assert batched.dtype == np.int64 and batched.tolist() == [3, 1]
    one = spaces.unflatten(DISCRETE, rows[0])
    assert isinstance(one, np.int64) and one == 3
