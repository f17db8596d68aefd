"""Round trips and rejections of the model topic's encoding."""
import numpy as np
import pytest

from rl_msgs_py import contract
from rl_msgs_py.codec import ContractError
from rl_msgs_py.model_codec import decode_model, decode_model_run, encode_model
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


RUN = 123456789


def test_round_trip_is_exact():
    model = random_model()
    run_id, back = decode_model_run(encode_model(model, RUN))
    assert run_id == RUN and back.start == model.start and back.initial is None
    assert np.array_equal(back.transition, model.transition)
    assert np.array_equal(back.reward, model.reward)
    assert np.array_equal(back.terminal, model.terminal)


def test_several_start_states_travel_as_the_start_distribution():
    """Taxi's episodes start in any of 300 states: the model says which, and how likely."""
    model = random_model()
    initial = np.array([0.0, 0.5, 0.0, 0.25, 0.25, 0.0, 0.0])
    model = TabularModel(model.transition, model.reward, model.terminal, 1, initial)
    msg = encode_model(model, RUN)
    assert msg.layout.data_offset == 4 + 2 * 3
    assert list(msg.data[:10]) == [RUN, 7.0, 3.0, 3.0, 1.0, 0.5, 3.0, 0.25, 4.0, 0.25]
    back = decode_model(msg)
    assert np.array_equal(back.start_distribution, initial) and back.start == 1


def test_layout_is_self_describing_and_sparse():
    model = random_model()
    msg = encode_model(model, RUN)
    assert [d.label for d in msg.layout.dim] == [contract.MODEL_AXIS,
                                                 ','.join(contract.MODEL_FIELDS)]
    assert msg.layout.dim[0].size == np.count_nonzero(model.transition)
    # run_id, n_states, n_actions, one start state: (state 1, probability 1)
    assert list(msg.data[:6]) == [RUN, 7.0, 3.0, 1.0, 1.0, 1.0]


def test_a_contract_v2_model_still_decodes_without_a_run_id():
    """What a bag recorded under v2 holds: header n_states, n_actions, start."""
    model = random_model()
    msg = encode_model(model, RUN)
    data = list(msg.data)
    msg.layout.data_offset = 3
    msg.data = [7.0, 3.0, 1.0] + data[6:]
    run_id, back = decode_model_run(msg)
    assert run_id is None and back.start == 1
    assert np.array_equal(back.transition, model.transition)


def _tampered(change):
    msg = encode_model(random_model(), RUN)
    data = list(msg.data)
    change(msg, data)
    msg.data = data
    return msg


H = 6   # the header of a one-start model


@pytest.mark.parametrize('change, words', [
    (lambda m, d: d.__setitem__(H + 3, 0.5), 'sum to'),               # first probability
    (lambda m, d: d.__setitem__(H + 0, 99.0), 'state'),               # state out of range
    (lambda m, d: d.__setitem__(H + 1, 0.5), 'whole'),                # fractional action
    (lambda m, d: d.__setitem__(H + 5, 0.5), 'terminal'),             # flag not 0/1
    (lambda m, d: d.__setitem__(4, 7.0), 'start state'),              # start out of range
    (lambda m, d: d.__setitem__(5, 0.5), 'sum to'),                   # start probabilities
    (lambda m, d: d.__setitem__(3, 2.0), 'layout'),                   # starts != the header
    (lambda m, d: d.__setitem__(0, 2.0 ** 53), 'run_id'),             # run id out of range
    (lambda m, d: d.pop(), 'values'),                                 # truncated data
    (lambda m, d: setattr(m.layout, 'data_offset', 0), 'layout'),     # no header
    (lambda m, d: setattr(m.layout.dim[0], 'label', 'env'), 'layout'),
])
def test_rejects_off_contract_messages(change, words):
    with pytest.raises(ContractError, match=words):
        decode_model(_tampered(change))
