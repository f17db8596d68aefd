"""Round trips and rejections of the model topic's encoding."""
import numpy as np
import pytest

from rl_msgs_py import contract
from rl_msgs_py.codec import ContractError
from rl_msgs_py.model_codec import decode_model, encode_model
from rl_core.tabular_model import TabularModel


def random_model(seed=0, n_states=7, n_actions=3, outcomes=3):
    rng = np.random.default_rng(seed)
    transition = np.zeros((n_states, n_actions, n_states))
    reward = np.zeros_like(transition)
    for s in range(n_states):
        for a in range(n_actions):
            nxt = rng.choice(n_states, size=outcomes, replace=False)
            transition[s, a, nxt] = rng.dirichlet(np.ones(outcomes))
            reward[s, a, nxt] = rng.normal(size=outcomes)
    terminal = np.zeros(n_states, dtype=bool)
    terminal[[2, 5]] = True
    for t in (2, 5):  # absorbing, as Gymnasium writes them
        transition[t] = 0.0
        reward[t] = 0.0
        transition[t, :, t] = 1.0
    return TabularModel(transition, reward, terminal, start=1)


def test_round_trip_is_exact():
    model = random_model()
    back = decode_model(encode_model(model))
    assert back.start == model.start
    assert np.array_equal(back.transition, model.transition)
    assert np.array_equal(back.reward, model.reward)
    assert np.array_equal(back.terminal, model.terminal)


def test_layout_is_self_describing_and_sparse():
    model = random_model()
    msg = encode_model(model)
    assert [d.label for d in msg.layout.dim] == [contract.MODEL_AXIS,
                                                 ','.join(contract.MODEL_FIELDS)]
    assert msg.layout.dim[0].size == np.count_nonzero(model.transition)
    assert list(msg.data[:3]) == [7.0, 3.0, 1.0]


def _tampered(change):
    msg = encode_model(random_model())
    data = list(msg.data)
    change(msg, data)
    msg.data = data
    return msg


@pytest.mark.parametrize('change, words', [
    (lambda m, d: d.__setitem__(3 + 3, 0.5), 'sum to'),               # first probability
    (lambda m, d: d.__setitem__(3 + 0, 99.0), 'state'),               # state out of range
    (lambda m, d: d.__setitem__(3 + 1, 0.5), 'whole'),                # fractional action
    (lambda m, d: d.__setitem__(3 + 5, 0.5), 'terminal'),             # flag not 0/1
    (lambda m, d: d.__setitem__(2, 7.0), 'start'),                    # start out of range
    (lambda m, d: d.pop(), 'values'),                                 # truncated data
    (lambda m, d: setattr(m.layout, 'data_offset', 0), 'header'),     # no header
    (lambda m, d: setattr(m.layout.dim[0], 'label', 'env'), 'layout'),
])
def test_rejects_off_contract_messages(change, words):
    with pytest.raises(ContractError, match=words):
        decode_model(_tampered(change))
