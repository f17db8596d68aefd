"""The env side of the lock-step protocol, without ROS: validation, stepping, layout, recovery."""
import numpy as np
import pytest

from rl_core.batches import make_action_batch
from rl_env_node.env_server import EnvServer, RepublishPolicy
from rl_env_node.envs.frozen_lake import FrozenLakeConfig, make_frozen_lake_vector

RUN = 77


class Clock:
    def __init__(self):
        self.now = 100.0

    def __call__(self):
        return self.now


def server(n=2, slippery=False, **kwargs):
    env = make_frozen_lake_vector(FrozenLakeConfig(is_slippery=slippery), n)
    return EnvServer(env, 0, RUN, **kwargs)


def one(outputs):
    """The output of a one-lane server's call (None when it published nothing)."""
    assert len(outputs) <= 1
    return outputs[0] if outputs else None


def act(s, rows, episode, step, action, run=RUN, agent=1):
    return one(s.on_action(make_action_batch(rows, episode, step, action, run, 0, agent)))


def test_each_kind_of_bad_action_is_counted_and_only_valid_ones_step():
    s = server()
    s.start()
    c = s.counters
    act(s, 0, 0, 0, 2)                       # valid: RIGHT
    assert c['accepted'] == 1 and s.step_id[0] == 1
    act(s, 0, 0, 0, 2)                       # the same action again
    assert c['rejected_duplicate'] == 1
    act(s, 0, 0, 5, 1)                       # a step that is not the current one
    act(s, 0, 7, 1, 1)                       # another episode
    assert c['rejected_stale'] == 2
    act(s, 0, 0, 1, 4)                       # no action 4 in Discrete(4)
    act(s, 2, 0, 0, 1)                       # no env 2 in a server of two
    assert c['rejected_out_of_range'] == 2
    act(s, 0, 0, 1, 1, run=RUN + 1)          # another run's action
    assert c['rejected_foreign'] == 1
    assert s.step_id.tolist() == [1, 0]
    act(s, 0, 0, 1, 2)                       # valid again: the server kept serving
    act(s, 1, 0, 0, 1)                       # and the other env steps independently
    assert c['accepted'] == 3 and s.step_id.tolist() == [2, 1]


def test_a_batch_steps_every_valid_row_once_and_rejects_the_rest():
    s = server()
    s.start()
    out = act(s, [0, 1, 1], [0, 0, 0], [0, 0, 0], [1, 1, 1])
    assert s.counters['accepted'] == 2 and s.counters['rejected_duplicate'] == 1
    assert out.reward.env_index.tolist() == [0, 1] == out.state.env_index.tolist()


def test_an_ended_episode_sends_its_final_row_and_the_next_first_row_together():
    s = server(n=2)
    first = one(s.start())
    assert first.reward is None and first.state.step_id.tolist() == [0, 0]
    # Deterministic 4x4: DOWN, DOWN, RIGHT, DOWN, RIGHT, RIGHT reaches the goal from 0.
    path = [1, 1, 2, 1, 2, 2]
    for k, a in enumerate(path):
        out = act(s, [0, 1], 0, k, [a, 0])     # env 1 bumps into the wall (LEFT) meanwhile
    assert out.reward.env_index.tolist() == [0, 1]
    assert out.reward.terminated.tolist() == [True, False]
    assert out.reward.reward.tolist() == [1.0, 0.0]
    # State rows: the stepped envs (same ids as the reward rows), then the new episode's row.
    assert out.state.env_index.tolist() == [0, 1, 0]
    assert out.state.episode_id.tolist() == [0, 0, 1]
    assert out.state.step_id.tolist() == [6, 6, 0]
    assert out.state.observation[:, 0].tolist() == [15.0, 0.0, 0.0]
    assert s.episode_id.tolist() == [1, 0] and s.counters['episodes'] == 1
    assert out.started.tolist() == [0]


def test_a_partial_answer_steps_those_envs_and_the_others_wait():
    s = server(n=4)
    s.start()
    out = act(s, [1, 3], 0, 0, [2, 2])
    assert out.state.env_index.tolist() == [1, 3] and s.step_id.tolist() == [0, 1, 0, 1]


def test_republishing_waits_for_a_period_then_backs_off_and_never_beats_the_round_trip():
    clock = Clock()
    s = server(n=3, republish=RepublishPolicy(period=0.5, max_period=4.0), clock=clock)
    s.start()
    clock.now += 0.4
    assert one(s.stalled()) is None
    clock.now += 0.2
    again = one(s.stalled())
    assert again.state.env_index.tolist() == [0, 1, 2] and s.counters['republished'] == 3
    clock.now += 0.6                          # the second attempt waits twice as long
    assert one(s.stalled()) is None
    clock.now += 0.5
    assert one(s.stalled()) is not None
    act(s, [0, 1, 2], 0, 0, [1, 1, 1])        # answered: the period starts over
    clock.now += 0.6
    assert one(s.stalled()).state.step_id.tolist() == [1, 1, 1]
    s.rtt = 1.0                               # an agent that takes a second per answer
    act(s, [0, 1, 2], 0, 1, [1, 1, 1])
    clock.now += 2.0
    assert one(s.stalled()) is None                # 4 round trips have not passed yet
    clock.now += 2.5
    assert one(s.stalled()) is not None


def test_a_republished_message_keeps_the_rows_order_of_the_one_it_repeats():
    """The agent acts on a message's rows in their order (an exploration draw each): a repeat
    in another order would make a lost message change a seeded run."""
    clock = Clock()
    s = server(n=4, clock=clock)
    s.start()
    for k, a in enumerate([1, 1, 2, 1, 2]):              # env 2 reaches the goal at step 6
        act(s, [3, 2, 0, 1], 0, k, [0, a, 0, 0])
    sent = one(s.on_action(make_action_batch([3, 2, 0, 1], 0, 5, [0, 2, 0, 0], RUN, 0, 1)))
    assert sent.state.env_index.tolist() == [3, 2, 0, 1, 2]     # stepped, then env 2's first
    clock.now += 1.0
    again = one(s.stalled())
    for field in ('env_index', 'episode_id', 'step_id', 'observation'):
        assert getattr(again.state, field).tolist() == getattr(sent.state, field).tolist()
    assert again.reward.env_index.tolist() == sent.reward.env_index.tolist()
    assert again.reward.reward.tolist() == sent.reward.reward.tolist()


def test_a_republished_first_state_brings_the_ended_episodes_final_row_and_reward_again():
    """A lost final reward must not lose the episode's last transition: until the next
    episode's step 0 is answered, its republish carries the final row and reward as well."""
    clock = Clock()
    s = server(n=2, clock=clock)
    s.start()
    for k, a in enumerate([1, 1, 2, 1, 2, 2]):          # env 0 reaches the goal at step 6
        act(s, [0, 1], 0, k, [a, 0])
    act(s, 1, 0, 6, 0)                                   # env 1 steps on; env 0 waits at 0
    clock.now += 1.0
    again = one(s.stalled())
    # past step 0, then first: env 0's final row before env 1's (its message was earlier)
    assert again.state.env_index.tolist() == [0, 1, 0]
    assert again.state.episode_id.tolist() == [0, 0, 1]
    assert again.state.step_id.tolist() == [6, 7, 0]
    assert again.state.observation[:, 0].tolist() == [15.0, 0.0, 0.0]
    assert again.reward.env_index.tolist() == [0, 1]
    assert again.reward.step_id.tolist() == [6, 7]
    assert again.reward.reward.tolist() == [1.0, 0.0]
    assert again.reward.terminated.tolist() == [True, False]
    assert s.awaiting.tolist() == [True, True]
    act(s, [0, 1], [1, 0], [0, 7], [1, 0])                # answered: the final row is done
    clock.now += 1.0
    again = one(s.stalled())
    assert again.state.step_id.tolist() == [1, 8] and again.reward.step_id.tolist() == [1, 8]


def test_a_reset_leaves_no_final_row_to_republish():
    clock = Clock()
    s = server(n=1, clock=clock)
    s.start()
    for k, a in enumerate([1, 1, 2, 1, 2, 2]):
        act(s, 0, 0, k, a)
    one(s.reset())                      # the episode that just began is abandoned at step 0
    clock.now += 1.0
    again = one(s.stalled())
    assert again.state.step_id.tolist() == [0] and again.reward is None


def test_a_republished_state_answered_twice_costs_a_cheap_duplicate():
    clock = Clock()
    s = server(n=1, clock=clock)
    s.start()
    clock.now += 1.0
    one(s.stalled())
    act(s, 0, 0, 0, 1)
    act(s, 0, 0, 0, 1)
    assert s.counters['accepted'] == 1 and s.counters['rejected_duplicate'] == 1


def test_an_exclusive_env_serves_its_first_agent_until_it_falls_silent():
    clock = Clock()
    s = server(n=1, exclusive_agent=True, agent_timeout=5.0, clock=clock)
    s.start()
    act(s, 0, 0, 0, 1, agent=10)
    act(s, 0, 0, 1, 1, agent=11)
    assert s.counters['rejected_foreign'] == 1 and s.step_id[0] == 1
    clock.now += 6.0
    act(s, 0, 0, 1, 1, agent=11)
    assert s.step_id[0] == 2 and s.bound_agent == (None, 11)


def test_an_exclusive_env_binds_its_agent_by_writer_not_by_the_id_it_carries():
    """A rogue copying the agent's id from its messages writes from another participant."""
    s = server(n=1, exclusive_agent=True, agent_timeout=5.0, clock=Clock())
    s.start()
    agent, rogue = b'agent-000000', b'rogue-000000'
    s.on_action(make_action_batch(0, 0, 0, 1, RUN, 0, 10), sender=agent)
    assert s.on_action(make_action_batch(0, 0, 1, 0, RUN, 0, 10), sender=rogue) == []
    assert s.counters['rejected_foreign'] == 1 and s.step_id[0] == 1
    assert s.on_action(make_action_batch(0, 0, 1, 1, RUN, 0, 10), sender=agent)
    assert s.step_id[0] == 2 and s.take_agents_recent() == {(agent, 10)}


def test_reset_abandons_the_episodes_in_flight():
    s = server(n=2)
    s.start()
    act(s, [0, 1], 0, 0, [1, 1])
    out = one(s.reset())
    assert out.reward is None and out.state.episode_id.tolist() == [1, 1]
    assert out.state.step_id.tolist() == [0, 0]
    assert act(s, 0, 0, 1, 1) is None and s.counters['rejected_stale'] == 1


def test_before_the_start_every_action_is_stale():
    s = server(n=1)
    assert act(s, 0, 0, 0, 1) is None and s.counters['rejected_stale'] == 1


def test_lanes_split_the_envs_into_batches_that_are_stepped_apart():
    s = server(n=5, lanes=2)                  # env i in lane i * 2 // 5: [0, 1, 2], [3, 4]
    first = s.start()
    assert [o.state.env_index.tolist() for o in first] == [[0, 1, 2], [3, 4]]
    assert [o.started.tolist() for o in first] == [[0, 1, 2], [3, 4]]
    out = s.on_action(make_action_batch([3, 4], 0, 0, [1, 1], RUN, 0, 1))
    assert len(out) == 1 and out[0].state.env_index.tolist() == [3, 4]
    assert s.step_id.tolist() == [0, 0, 0, 1, 1]
    # An answer that mixes lanes is stepped lane by lane: the lanes stay apart.
    out = s.on_action(make_action_batch([4, 0, 3, 1, 2], 0, [1, 0, 1, 0, 0], 1, RUN, 0, 1))
    assert [o.reward.env_index.tolist() for o in out] == [[0, 1, 2], [4, 3]]
    assert [o.state.env_index.tolist() for o in out] == [[0, 1, 2], [4, 3]]
    assert out[0].state.batch < out[1].state.batch


def test_lanes_are_republished_and_reset_each_in_its_own_message():
    clock = Clock()
    s = server(n=4, lanes=2, clock=clock)
    s.start()
    s.on_action(make_action_batch([0, 1], 0, 0, [1, 1], RUN, 0, 1))
    clock.now += 10.0
    again = s.stalled()
    assert [o.state.env_index.tolist() for o in again] == [[0, 1], [2, 3]]
    assert again[0].reward.env_index.tolist() == [0, 1] and again[1].reward is None
    assert [o.state.episode_id.tolist() for o in s.reset()] == [[1, 1], [1, 1]]


def test_a_lane_steps_exactly_as_it_would_in_a_server_of_its_own_envs():
    # Per-env random streams: the lanes' interleaving does not change any env's episode.
    laned, plain = server(n=4, slippery=True, lanes=2), server(n=4, slippery=True)
    laned.start(), plain.start()
    rng = np.random.default_rng(3)
    for _ in range(200):
        actions = rng.integers(4, size=4)
        ids = (plain.episode_id.copy(), plain.step_id.copy())
        for rows in ([2, 3], [0, 1]):
            laned.on_action(make_action_batch(rows, ids[0][rows], ids[1][rows],
                                              actions[rows], RUN, 0, 1))
        plain.on_action(make_action_batch([0, 1, 2, 3], *ids, actions, RUN, 0, 1))
        assert laned.observation.tolist() == plain.observation.tolist()
        assert laned.episode_id.tolist() == plain.episode_id.tolist()


def test_more_lanes_than_envs_are_refused():
    with pytest.raises(ValueError, match='lanes'):
        server(n=2, lanes=3)


def test_the_one_row_step_is_the_batch_step():
    """A one-env FrozenLake server takes its plain-Python one-row step; one forced onto the
    batch path gets the same random traffic (valid, repeated, stale, out of range): the same
    outputs, counters and env state, draw for draw."""
    rng = np.random.default_rng(0)
    fast, slow = (server(1, slippery=True, clock=Clock()) for _ in range(2))
    assert fast._step_one is not None
    slow._step_one = None
    for s in (fast, slow):
        s.start()
    for _ in range(3000):
        episode, step = int(fast.episode_id[0]), int(fast.step_id[0])
        kind = rng.random()
        if kind < 0.8:
            row = (0, episode, step, int(rng.integers(4)))
        elif kind < 0.9:
            row = (0, episode, max(step - 1, 0), int(rng.integers(4)))   # a duplicate or stale
        else:
            row = (int(rng.integers(2)), episode, step, int(rng.integers(-1, 6)))
        outputs = [s.on_action(make_action_batch(*row, RUN, 0, 1)) for s in (fast, slow)]
        assert len(outputs[0]) == len(outputs[1])
        for a, b in zip(*outputs):
            for field in ('env_index', 'episode_id', 'step_id', 'observation'):
                assert np.array_equal(getattr(a.state, field), getattr(b.state, field))
            for field in ('env_index', 'episode_id', 'step_id', 'reward', 'terminated',
                          'truncated'):
                assert np.array_equal(getattr(a.reward, field), getattr(b.reward, field))
            assert a.state.batch == b.state.batch
            assert np.array_equal(a.started if a.started is not None else [],
                                  b.started if b.started is not None else [])
    assert fast.counters == slow.counters
    assert fast.counters['episodes'] > 50
    assert np.array_equal(fast.env.unwrapped.state, slow.env.unwrapped.state)
