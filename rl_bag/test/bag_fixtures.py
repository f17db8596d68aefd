"""Helpers for the pure tests: CDR bytes made by an independent serializer (rosbags), and small
bags written by rl_bag's own writer."""
from __future__ import annotations

import json

import numpy as np
from rclpy.serialization import serialize_message
from rosbags.typesys import Stores, get_typestore

from rl_bag.metadata import TopicInfo
from rl_bag.writer import BagWriter
from rl_msgs_py import codec, contract
from rl_runtime.msgdefs import DefinitionSource
from rl_runtime.qos_profiles import Qos

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)


def _msg(type_name: str, **fields):
    return TYPESTORE.types[type_name](**fields)


def float64_multi_array(rows: list[list[float]], row_label: str, col_label: str) -> bytes:
    Dim = TYPESTORE.types['std_msgs/msg/MultiArrayDimension']
    data = np.asarray(rows, dtype=np.float64)
    n, m = data.shape
    layout = _msg('std_msgs/msg/MultiArrayLayout',
                  dim=[Dim(label=row_label, size=n, stride=n * m),
                       Dim(label=col_label, size=m, stride=m)], data_offset=0)
    msg = _msg('std_msgs/msg/Float64MultiArray', layout=layout, data=data.ravel())
    return bytes(TYPESTORE.serialize_cdr(msg, 'std_msgs/msg/Float64MultiArray'))


def string(text: str) -> bytes:
    return bytes(TYPESTORE.serialize_cdr(_msg('std_msgs/msg/String', data=text),
                                         'std_msgs/msg/String'))


STATS_FIELDS = 'env_index,episode_id,return,length,success_rate,evaluation,epsilon'


def episode_stats(rows: list[dict]) -> bytes:
    names = STATS_FIELDS.split(',')
    return float64_multi_array([[float(r[k]) for k in names] for r in rows], 'episode',
                               STATS_FIELDS)


def description(rows=('SFFF', 'FHFH', 'FFFH', 'HFFG')) -> bytes:
    return string(json.dumps({'env_id': 'FrozenLake-v1', 'map': list(rows),
                              'action_names': ['LEFT', 'DOWN', 'RIGHT', 'UP'],
                              'contract_version': 1}))


# --- small bags ---------------------------------------------------------------------------------

SOURCE = DefinitionSource()
STREAM = Qos(history='unknown', depth=0, liveliness='automatic')
LATCHED = Qos(history='unknown', depth=0, durability='transient_local', liveliness='automatic')
T0 = 1_700_000_000_000_000_000


def topics():
    return [TopicInfo('/run/state', 'std_msgs/msg/Float64MultiArray', 'cdr', [STREAM],
                      SOURCE.type_hash('std_msgs/msg/Float64MultiArray')),
            TopicInfo('/run/description', 'std_msgs/msg/String', 'cdr', [LATCHED],
                      SOURCE.type_hash('std_msgs/msg/String'))]


def write_bag(path, n=200, options=None, close=True, flush_every=50):
    writer = BagWriter(str(path), options)
    for topic in topics():
        writer.add_topic(topic, SOURCE.get(topic.type))
    writer.add_metadata('rl_bag.run', {'git_commit': 'abc', 'seed': 3})
    writer.write('/run/description', string('{"map": ["SF", "FG"]}'), T0, T0 - 10, 1)
    sent = []
    for i in range(n):
        data = float64_multi_array([[0, i, 0, i % 4]], 'env',
                                   'env_index,episode_id,step_id,observation')
        writer.write('/run/state', data, T0 + (i + 1) * 1_000_000, T0 + i * 1_000_000, i + 1)
        sent.append(data)
        if (i + 1) % flush_every == 0:
            writer.flush()
    if close:
        writer.close()
    return writer, sent


# --- runs of each kind, their messages made by the contract's own codec ----------------------

class RunBag:
    """A bag of one run in namespace ``ns``: messages encoded by ``rl_msgs_py.codec`` and
    serialised by rclpy, one millisecond apart, with per-topic sequence numbers."""

    TYPES = {'Float64MultiArray': 'std_msgs/msg/Float64MultiArray',
             'Int64MultiArray': 'std_msgs/msg/Int64MultiArray', 'String': 'std_msgs/msg/String',
             'DiagnosticArray': 'diagnostic_msgs/msg/DiagnosticArray'}

    def __init__(self, path, ns='/lab'):
        self.writer = BagWriter(str(path))
        self.ns = ns
        self.t = T0
        self.sequence = {}

    def publish(self, leaf: str, msg) -> None:
        topic = f'{self.ns}/{leaf}'
        if not self.writer.has_topic(topic):
            kind = self.TYPES[type(msg).__name__]
            self.writer.add_topic(TopicInfo(topic, kind, 'cdr', [STREAM],
                                            SOURCE.type_hash(kind)), SOURCE.get(kind))
        self.t += 1_000_000
        self.sequence[topic] = self.sequence.get(topic, 0) + 1
        self.writer.write(topic, serialize_message(msg), self.t, self.t, self.sequence[topic])

    def parameters(self, node: str, values: dict) -> None:
        self.writer.add_metadata('rl_bag.parameters', {'node': f'{self.ns}/{node}',
                                                        'parameters': json.dumps(values)})

    def close(self) -> None:
        self.writer.close()


def frozen_lake_run(path, algorithm='q_learning', train=100, evaluations=200, p_eval=0.7,
                    seed=0):
    """A FrozenLake run: ``train`` training episodes, then ``evaluations`` greedy ones that
    reach the goal with probability ``p_eval``; returns the episode rows written."""
    rng = np.random.default_rng(seed)
    bag = RunBag(path)
    bag.parameters('agent_node', {'algorithm': algorithm, 'seed': seed})
    bag.publish('description', codec.encode_description({
        'env_id': 'FrozenLake-v1', 'map': ['SFFF', 'FHFH', 'FFFH', 'HFFG'],
        'action_names': ['LEFT', 'DOWN', 'RIGHT', 'UP']}))
    rows = []
    for ep in range(train + evaluations):
        evaluation = ep >= train
        success = rng.random() < (p_eval if evaluation else 0.3)
        rows.append(dict(env_index=0, episode_id=ep, length=int(rng.integers(3, 30)),
                         evaluation=evaluation, epsilon=0.0 if evaluation else 0.5,
                         success_rate=0.0, **{'return': float(success)}))
        window = [r['return'] > 0 for r in rows if r['evaluation'] == evaluation][-100:]
        rows[-1]['success_rate'] = float(np.mean(window))
        bag.publish('episode_stats', codec.encode_episode_stats([rows[-1]]))
    q = np.zeros((16, 4))
    q[np.arange(16), np.arange(16) % 4] = 1.0
    bag.publish('q_table', codec.encode_q_table(q))
    bag.close()
    return rows


def bandit_run(path, theta=(0.2, 0.5, 0.8), horizon=400, episodes=1, arm_values=True,
               strategy='ucb1', seed=0, stop_after=None, drift=0.0, begun=0):
    """A bandit run pulling the best arm ever more often (``stop_after`` pulls < horizon: the
    recording ends in the middle of the first episode; ``begun`` pulls: of one more episode
    after the ``episodes`` finished ones, as a demo stopping in the next episode leaves it,
    not in what is returned); returns what the env knew:
    {'pulls': env x arm counts, 'final_regret': per episode, 'optimal': all flags,
    'theta0': theta at each episode start}. With ``drift`` the arms take a random-walk step
    after every pull and arm_values is sent again every ``contract.ARM_VALUES_EVERY`` pulls."""
    theta = np.asarray(theta, dtype=np.float64)
    arms, best = len(theta), int(np.argmax(theta))
    rng = np.random.default_rng(seed)
    bag = RunBag(path, ns='/bandit')
    bag.parameters('agent_node', {'algorithm': strategy, 'seed': seed})
    bag.publish('description', codec.encode_description({
        'env_id': 'Bandit-v0', 'action_space': {'type': 'Discrete', 'n': arms},
        'action_names': [f'arm {i}' for i in range(arms)],
        'parameters': {'arms': arms, 'distribution': 'bernoulli', 'reward_std': 1.0,
                       'horizon': horizon, 'drift': drift}}))
    pulls, finals, flags, starts = np.zeros((1, arms), dtype=np.int64), [], [], []
    initial = theta.copy()
    for episode in range(episodes + bool(begun)):
        partial = episode == episodes
        if partial:                     # what is begun is not returned
            truth = {'pulls': pulls.copy(), 'final_regret': list(finals),
                     'optimal': np.array(flags), 'theta0': list(starts)}
        theta = initial.copy()          # a new episode restarts the same bandit
        starts.append(theta.copy())
        regret = 0.0
        for step in range(begun if partial else horizon if stop_after is None else stop_after):
            if arm_values and step % (contract.ARM_VALUES_EVERY if drift else horizon) == 0:
                bag.publish('arm_values', codec.encode_arm_values(theta[None, :]))
            best = int(np.argmax(theta))
            explore = rng.random() < 1.0 / np.sqrt(step + 1)
            arm = int(rng.integers(arms)) if explore else best
            bag.publish('action', codec.encode_action(
                codec.make_action_batch(0, episode, step, arm)))
            reward = float(rng.random() < theta[arm])
            bag.publish('reward', codec.encode_reward(codec.make_reward_batch(
                0, episode, step + 1, reward, False, step + 1 == horizon)))
            regret += theta[best] - theta[arm]
            bag.publish('regret', codec.encode_regret(codec.make_regret_batch(
                0, episode, step + 1, theta[best] - theta[arm], regret, arm == best)))
            pulls[0, arm] += 1
            flags.append(arm == best)
            if drift:
                theta = np.clip(theta + drift * rng.standard_normal(arms), 0.0, 1.0)
        finals.append(regret)
        if stop_after is not None or partial:
            break
        bag.publish('episode_stats', codec.encode_episode_stats([dict(
            env_index=0, episode_id=episode, length=horizon, evaluation=False, epsilon=0.0,
            success_rate=0.0, **{'return': 0.0})]))
        bag.publish('q_table', codec.encode_q_table(theta[None, :]))   # 1 x K estimates
    bag.close()
    return truth if begun else {'pulls': pulls, 'final_regret': finals,
                                'optimal': np.array(flags), 'theta0': starts}


def goal_run(path, env_id, ends, reward_rows=True):
    """A run of ``env_id`` (env 0) whose episodes end as ``ends`` says, in order: (return,
    length, terminated, evaluation) each; the final reward row of each episode carries its
    ``terminated`` (else ``truncated``) flag, and is left out with ``reward_rows=False``."""
    bag = RunBag(path)
    bag.parameters('agent_node', {'algorithm': 'q_learning', 'seed': 0})
    bag.publish('description', codec.encode_description({
        'env_id': env_id, 'observation_space': {'type': 'Discrete', 'n': 500},
        'action_space': {'type': 'Discrete', 'n': 6}}))
    for episode, (episode_return, length, terminated, evaluation) in enumerate(ends):
        if reward_rows:
            bag.publish('reward', codec.encode_reward(codec.make_reward_batch(
                0, episode, length, -1.0, terminated, not terminated)))
        bag.publish('episode_stats', codec.encode_episode_stats([dict(
            env_index=0, episode_id=episode, length=length, evaluation=evaluation,
            epsilon=0.0 if evaluation else 0.5, success_rate=0.0,
            **{'return': episode_return})]))
    bag.close()
