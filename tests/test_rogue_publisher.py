"""A rogue publisher floods the action topic with garbage: every message is rejected and
counted, the env keeps serving, and training is exactly what it would have been without it."""
import numpy as np
from std_msgs.msg import Float64MultiArray, Int64MultiArray

from rl_agent_node.finite_horizon import policy_return
from rl_env_node.envs.frozen_lake import FrozenLakeConfig, make_frozen_lake, tabular_model
from rl_msgs_py import codec, contract
from ros_harness import TRAINING_PARAMS, in_process_q_table

SEED, EPISODES = 2, 1500


def garbage(rng, current, run_id):
    """One of several kinds of bad action message; ``current`` is the env's latest (ep, k).
    The rogue knows the env's run id (it is in the latched description), so its row-level
    garbage reaches the row checks; one kind uses another run's id."""
    kind = rng.integers(7)
    msg = Int64MultiArray()
    if kind == 0:                                   # no layout at all
        msg.data = rng.integers(-5, 5, size=4).tolist()
    elif kind == 1:                                 # wrong field labels
        msg = codec.encode_action(codec.make_action_batch([0], 0, 0, [1], run_id))
        msg.layout.dim[1].label = 'a,b,c,d'
    elif kind == 2:                                 # size and data disagree
        msg = codec.encode_action(codec.make_action_batch([0], 0, 0, [1], run_id))
        msg.data = msg.data.tolist() + [7]
    elif kind == 3:                                 # env index out of range
        msg = codec.encode_action(codec.make_action_batch([9], *current, [1], run_id))
    elif kind == 4:                                 # the current step, an impossible action
        msg = codec.encode_action(codec.make_action_batch([0], *current, [42], run_id))
    elif kind == 5:                                 # an old step
        msg = codec.encode_action(codec.make_action_batch(
            [0], max(current[0] - 1, 0), int(rng.integers(100)), [0], run_id))
    else:                                           # another env run's action
        msg = codec.encode_action(codec.make_action_batch([0], *current, [0], run_id + 1))
    return msg


def test_flood_of_garbage_is_rejected_and_counted_while_training_succeeds(run_harness):
    ns = '/rogue'
    run_harness.start_env(namespace=ns, parameters={'seed': SEED})
    run_harness.start_agent(namespace=ns, parameters={
        'seed': SEED, 'train_episodes': EPISODES, 'q_table_every': 0, **TRAINING_PARAMS})
    monitor = run_harness.monitor(ns)
    rogue_pub = monitor.create_publisher(Int64MultiArray, contract.TOPIC_ACTION,
                                         contract.STREAM_QOS)
    current = [0, 0]

    def on_state(msg):
        batch = codec.decode_state(msg)
        current[:] = [int(batch.episode_id[0]), int(batch.step_id[0])]

    monitor.create_subscription(Float64MultiArray, contract.TOPIC_STATE, on_state,
                                contract.STREAM_QOS)
    rng = np.random.default_rng(0)
    sent = 0
    assert monitor.spin_until(lambda: monitor.description is not None, 30)
    run_id = int(monitor.description['run_id'])

    def flood():
        nonlocal sent
        for _ in range(5):
            rogue_pub.publish(garbage(rng, tuple(current), run_id))
            sent += 1

    monitor.create_timer(0.01, flood)   # ~500 garbage messages a second
    assert monitor.spin_until(lambda: len(monitor.training_episodes()) >= EPISODES, 900)
    monitor.spin_until(lambda: monitor.q_tables_received >= 1, 30)
    assert monitor.spin_until(
        lambda: monitor.counter('env_node: action input', 'accepted') > 0, 10)
    counts = {k: monitor.counter('env_node: action input', f'rejected_{k}')
              for k in ('malformed', 'out_of_range', 'stale', 'foreign')}
    print(f'sent {sent} rogue messages; rejected {counts}')
    assert sent > 5000
    assert all(v > 100 for v in counts.values()), counts
    # Training was not disturbed at all: the Q-table is the one of the same seeded run
    # without any rogue, and its greedy policy is near-optimal.
    assert np.array_equal(monitor.q_table, in_process_q_table(SEED, EPISODES))
    model = tabular_model(make_frozen_lake(FrozenLakeConfig()))
    assert policy_return(model, monitor.q_table.argmax(axis=1), 100) >= 0.70
