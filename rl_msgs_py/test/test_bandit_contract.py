"""The contract's bandit additions: regret rows, action counts, double-array parameters."""
import array

import numpy as np
import pytest
from std_msgs.msg import Int64MultiArray

from rl_msgs_py import codec, contract
from rl_core.config import ConfigError
from rl_core.random_streams import BlockDraws, UniformTape


def test_regret_round_trip():
    batch = codec.make_regret_batch([0, 1], [2, 2], [1, 10], [0.3, 0.0], [0.3, 4.2],
                                    [False, True])
    msg = codec.encode_regret(batch)
    assert msg.layout.dim[1].label == ','.join(contract.REGRET_FIELDS) == \
        'env_index,episode_id,step_id,expected_regret,cumulative_regret,optimal'
    out = codec.decode_regret(msg)
    for f in batch.__dataclass_fields__:
        assert np.array_equal(getattr(out, f), getattr(batch, f))


def test_generic_step_info_encoding_is_the_regret_encoding():
    rows = [[0, 1, 5, 0.25, 1.5, 0.0]]
    a = codec.encode_step_info(contract.STEP_INFO_FIELDS[contract.TOPIC_REGRET], rows)
    b = codec.encode_regret(codec.make_regret_batch(0, 1, 5, 0.25, 1.5, False))
    assert a == b


def test_regret_decoder_rejects_negative_regret_and_bad_flags():
    msg = codec.encode_regret(codec.make_regret_batch(0, 0, 1, 0.1, 0.1, True))
    bad = list(msg.data)
    h = msg.layout.data_offset      # the stream header (run id, batch) comes first
    bad[h + 3] = -0.5
    msg.data = bad
    with pytest.raises(codec.ContractError) as err:
        codec.decode_regret(msg)
    assert err.value.reason == codec.OUT_OF_RANGE
    bad[h + 3], bad[h + 5] = 0.1, 0.5
    msg.data = bad
    with pytest.raises(codec.ContractError):
        codec.decode_regret(msg)


def test_action_counts_round_trip_and_validation():
    counts = np.array([[3, 0, 7]])
    msg = codec.encode_action_counts(counts)
    assert isinstance(msg, Int64MultiArray)
    assert [d.label for d in msg.layout.dim] == ['state', 'action']
    assert np.array_equal(codec.decode_action_counts(msg), counts)
    msg.data = [3, -1, 7]
    with pytest.raises(codec.ContractError):
        codec.decode_action_counts(msg)


# --- tuple[float, ...] config fields -------------------------------------------------------

from dataclasses import dataclass  # noqa: E402

from rl_core.config import ValidatedConfig, param  # noqa: E402


@dataclass(frozen=True)
class WithArray(ValidatedConfig):
    values: tuple[float, ...] = param((), 'Numbers.')
    unit: tuple[float, ...] = param((0.5,), 'Numbers in [0, 1].', low=0.0, high=1.0)


def test_float_arrays_accept_any_numbers_and_normalise_to_float_tuples():
    cfg = WithArray(values=[1, 2.5, np.float64(3)], unit=array.array('d', [0.0, 1.0]))
    assert cfg.values == (1.0, 2.5, 3.0) and all(type(v) is float for v in cfg.values)
    assert cfg.unit == (0.0, 1.0)
    assert cfg.as_dict() == {'values': [1.0, 2.5, 3.0], 'unit': [0.0, 1.0]}
    assert WithArray().values == ()


@pytest.mark.parametrize('kw', [
    {'values': 'abc'}, {'values': [True]}, {'values': [1.0, 'x']}, {'values': 3.0},
    {'values': [float('inf')]}, {'unit': [0.5, 1.5]}, {'unit': [-0.1]}])
def test_bad_float_arrays_name_the_parameter(kw):
    with pytest.raises(ConfigError) as err:
        WithArray(**kw)
    assert err.value.name == next(iter(kw))


# --- per-run random streams ------------------------------------------------------------------

def test_block_draws_equal_one_call_per_step_whatever_the_block():
    for kind, shape in (('random', ()), ('standard_normal', (4,))):
        stepwise = BlockDraws([np.random.default_rng(s) for s in (1, 2)], shape, kind, block=1)
        blocked = BlockDraws([np.random.default_rng(s) for s in (1, 2)], shape, kind, block=7)
        for _ in range(30):
            assert np.array_equal(stepwise.next(), blocked.next())
        alone = np.random.default_rng(2)
        again = BlockDraws([np.random.default_rng(s) for s in (1, 2)], shape, kind, block=5)
        for _ in range(12):
            assert np.array_equal(again.next()[1], getattr(alone, kind)(shape))


def test_uniform_tape_reads_each_run_in_order_at_its_own_rate():
    tape = UniformTape([np.random.default_rng(s) for s in (5, 6)], capacity=8)
    alone = [np.random.default_rng(5).random(100), np.random.default_rng(6).random(100)]
    read = [[], []]
    rates = np.array([3, 5])
    for _ in range(15):
        tape.reserve(5)
        for r in range(2):
            read[r] += tape.peek(np.full(rates[r], r), np.arange(rates[r])).tolist()
        tape.advance(rates)
    assert read[0] == alone[0][:45].tolist() and read[1] == alone[1][:75].tolist()
