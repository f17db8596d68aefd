"""A rogue node for the fault tests, run as its own process (its own interpreter and GIL, so it
publishes at the highest rate one rclpy publisher reaches):

    python tests/rogue.py NAMESPACE flood-actions [--kinds oversized,malformed,...]
    python tests/rogue.py NAMESPACE flood-inputs [--kinds ...] [--oversized-rows 50000]
    python tests/rogue.py NAMESPACE forge-terminal
    python tests/rogue.py NAMESPACE forge-description
    python tests/rogue.py NAMESPACE flood-descriptions
    python tests/rogue.py NAMESPACE copy-descriptions
    python tests/rogue.py NAMESPACE inject-actions
    python tests/rogue.py NAMESPACE eavesdrop
    python tests/rogue.py NAMESPACE forge-stats [--name agent_node]
    python tests/rogue.py NAMESPACE poison-gradients [--rate 200]
    python tests/rogue.py NAMESPACE fuzz --count 1500 --gradients /a3c/a3c_gradients

It reads the real env's run id from the latched description, as any node on the domain can,
so its garbage passes the run check where the kind says so. On SIGINT / SIGTERM it prints one
line ``rogue: received D descriptions S states`` and one ``rogue: sent N ...`` (the figures a
test reports) and exits 0.
"""
from __future__ import annotations

import argparse
import itertools
import json
import signal
import sys
import threading
import time

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.duration import Duration
from rclpy.signals import SignalHandlerOptions
from rclpy.serialization import serialize_message
from std_msgs.msg import Float64MultiArray, Int64MultiArray, String

from rl_core.batches import make_action_batch, make_reward_batch, make_state_batch
from rl_msgs_py import a3c_codec, codec, contract

# Rows of an oversized message by default: 5,000 rows of 4 int64 values, 160 kB, far above any
# num_envs. (50,000 rows, 1.6 MB, are refused the same way, by their size alone,
# ``--oversized-rows 50000``; but every reader and writer of the stream QoS keeps up to 1000
# samples, each slot grown to the largest one seen: in a flood of 1.6 MB messages each process
# grew to 1.6 GB.)
OVERSIZED_ROWS = 5_000
# 'oversized' and 'longer' are longer than any valid message (after a few of them the env has
# DDS ignore the rogue's participant); the others are not, and are refused one by one.
ACTION_KINDS = ('oversized', 'longer', 'malformed', 'foreign', 'stale')
INPUT_KINDS = ('oversized', 'malformed', 'foreign')


class Stop(Exception):
    pass


# Set by SIGINT/SIGTERM; the loops below raise Stop when they see it. Raising from the handler
# itself could land inside rclpy's executor, which may swallow it (a rogue then never stopped).
STOPPING = threading.Event()


def _stop(signum, frame):
    STOPPING.set()


def spin_once(node, timeout_sec: float) -> None:
    rclpy.spin_once(node, timeout_sec=timeout_sec)
    if STOPPING.is_set():
        raise Stop


def action_payloads(kinds, run_id: int, rng, oversized_rows: int = OVERSIZED_ROWS
                    ) -> list[bytes]:
    """Serialized action messages, every one of which the env must refuse."""
    out = []

    def action(rows, run=run_id, episode=0, step=0, value=0):
        return codec.encode_action_raw(make_action_batch(
            np.arange(rows) % 1, episode, step, value, run, 0, 7))
    one = action(1)
    if 'oversized' in kinds:                            # many more rows than num_envs
        out.append(action(oversized_rows))
    if 'longer' in kinds:                               # (for an env of one or two envs)
        out += [one + b'\x00' * 40,                       # data longer than announced
                action(3)]                                 # 3 rows, more than num_envs
    if 'malformed' in kinds:
        out += [one.replace(b'env_index', b'env_indey'),   # wrong field label, same size
                one[:-8],                                  # data shorter than announced
                b'\x00\x01\x00\x00' + rng.bytes(60),       # not a layout at all
                b'\x07' * 24]                              # not CDR
    if 'foreign' in kinds:                              # another run's action
        out.append(action(1, run=(run_id + 1) % 2**52))
    if 'stale' in kinds:   # the real run, steps no episode reaches (the step limit is 100):
        # steps 0-4 of episode 0 would be the run's very first ones, and the env would take
        # a rogue's action that came before the agent's
        out += [action(1, episode=0, step=1000 + k) for k in range(5)]
    return out


def input_payloads(kinds, run_id: int, rng, oversized_rows: int = OVERSIZED_ROWS
                   ) -> tuple[list[bytes], list[bytes]]:
    """Serialized state and reward messages the agent must refuse or ignore (all of them come
    from a writer that is not the env's: refused by that alone)."""
    state = codec.encode_state_raw(make_state_batch([0], 0, 1, [[0.0]], run_id, 0))
    reward = codec.encode_reward_raw(make_reward_batch([0], 0, 1, [1.0], [True], [False],
                                                       run_id, 0))
    states, rewards = [], []
    if 'oversized' in kinds:
        rows = np.zeros(oversized_rows, int)
        states.append(codec.encode_state_raw(make_state_batch(
            rows, 0, 1, np.zeros((oversized_rows, 1)), run_id, 0)))
        rewards.append(codec.encode_reward_raw(make_reward_batch(
            rows, 0, 1, np.ones(oversized_rows), np.ones(oversized_rows, bool),
            np.zeros(oversized_rows, bool), run_id, 0)))
    if 'malformed' in kinds:
        states += [state.replace(b'observation', b'observatiom'), state[:-8],
                   b'\x00\x01\x00\x00' + rng.bytes(60),
                   codec.encode_state_raw(make_state_batch([0], 0, 1, [[99.0]], run_id, 0))]
        rewards += [reward.replace(b'terminated', b'terminatex'), reward[:-8], b'\x07' * 24,
                    codec.encode_reward_raw(make_reward_batch([5], 0, 1, [1.0], [True],
                                                              [False], run_id, 0))]
    if 'foreign' in kinds:                              # another run's
        states.append(codec.encode_state_raw(make_state_batch([0], 0, 1, [[0.0]], run_id + 1,
                                                              0)))
        rewards.append(codec.encode_reward_raw(make_reward_batch(
            [0], 0, 1, [1.0], [True], [False], run_id + 1, 0)))
    return states, rewards


# The kinds of message the fuzzer mutates, each sent --count times.
FUZZ_KINDS = ('description', 'model', 'state', 'reward', 'action', 'gradient',
              'episode_stats')
# Values a mutated description field takes: wrong types, out of range, huge.
FUZZ_VALUES = (-1, 0, 1, 10**12, 2**63, -2**63, 1.5, float('nan'), 'x', 'a' * 5000, None, True,
               [], [1, 2], {}, {'type': 'Box', 'shape': [3]}, {'type': 'Discrete', 'n': -3},
               {'type': 'Discrete', 'n': 10**9}, {'n': 'x'}, [[0] * 50] * 50)
# Integers written over a 4- or 8-byte window of a serialized message (lengths, sizes, ids).
FUZZ_WORDS = (0, 1, 2**31 - 1, 2**32 - 1, 2**63 - 1, 2**64 - 1, 1000, 10**9)
# Doubles written over an 8-byte slot (a value of a Float64MultiArray).
FUZZ_DOUBLES = (float('nan'), float('inf'), -float('inf'), 1e300, -1e300, -1.0, 1e12, 0.5,
                2.0**53, -0.0)


def mutate_bytes(data: bytes, rng) -> bytes:
    """One random mutation of a serialized message: bytes changed, a word or a double
    written over, cut short, lengthened, or replaced by noise of about its size."""
    b = bytearray(data)
    how = rng.integers(6)
    if how == 0 and b:
        for i in rng.integers(0, len(b), rng.integers(1, 9)):
            b[i] = rng.integers(256)
    elif how == 1 and len(b) >= 8:
        width = 4 if rng.random() < 0.5 else 8
        at = int(rng.integers(0, len(b) - width + 1))
        word = int(FUZZ_WORDS[rng.integers(len(FUZZ_WORDS))]) % 2**(8 * width)
        b[at:at + width] = word.to_bytes(width, 'little')
    elif how == 2 and len(b) >= 16:
        at = int(rng.integers(0, (len(b) - 8) // 8 + 1)) * 8
        b[at:at + 8] = np.float64(FUZZ_DOUBLES[rng.integers(len(FUZZ_DOUBLES))]).tobytes()
    elif how == 3:
        del b[int(rng.integers(0, len(b) + 1)):]
    elif how == 4:
        b += rng.bytes(int(rng.integers(1, 64)))
    else:
        return rng.bytes(int(rng.integers(0, len(b) + 16)))
    return bytes(b)


def mutate_description(description: dict, rng) -> bytes:
    """A serialized String: the description with a field (or a space's field) given a wrong
    value, removed or added, or its text cut or changed, or its CDR bytes mutated."""
    body = json.loads(json.dumps(description))
    how = rng.integers(4)
    if how <= 1:
        target = body
        if how == 1:
            space = body.get('observation_space' if rng.random() < 0.5 else 'action_space')
            target = space if isinstance(space, dict) else body
        keys = sorted(target) + ['junk']
        key = keys[rng.integers(len(keys))]
        if rng.random() < 0.15:
            target.pop(key, None)
        else:
            target[key] = FUZZ_VALUES[rng.integers(len(FUZZ_VALUES))]
        text = json.dumps(body)
    else:
        text = json.dumps(body)
        if how == 2:
            text = text[:int(rng.integers(0, len(text)))]
        else:
            chars = list(text)
            for i in rng.integers(0, len(chars), rng.integers(1, 6)):
                chars[i] = chr(int(rng.integers(32, 127)))
            text = ''.join(chars)
    data = serialize_message(String(data=text))
    return mutate_bytes(data, rng) if rng.random() < 0.2 else data


def fuzz_payloads(templates: dict, count: int, rng) -> dict:
    """``count`` mutated serialized messages of each kind, from a valid message of each
    (``templates``: kind -> bytes, the description as a dict)."""
    out = {}
    for kind in FUZZ_KINDS:
        if kind == 'description':
            out[kind] = [mutate_description(templates[kind], rng) for _ in range(count)]
        else:
            out[kind] = [mutate_bytes(templates[kind], rng) for _ in range(count)]
    return out


class Rogue:

    def __init__(self, namespace: str, name: str = 'rogue'):
        self.node = rclpy.create_node(name, namespace=namespace)
        self.description = None
        self.node.create_subscription(String, contract.TOPIC_DESCRIPTION, self.on_description,
                                      contract.LATCHED_QOS)
        self.sent = 0
        self.answered = 0
        self.rate = 0.0           # flood messages a second (0: full speed)
        self.received = {'descriptions': 0, 'states': 0}   # of the real env's
        self.figures = {}

    def wait_delivered(self, timeout_s: float = 2.0) -> None:
        """Until every reader has acknowledged what was published (at most ``timeout_s`` per
        publisher): the figures printed at the end count messages the readers got, not ones
        still queued when the process exits."""
        for pub in self.node.publishers:
            pub.wait_for_all_acked(Duration(seconds=timeout_s))

    def on_description(self, msg):
        try:
            description = codec.decode_description(msg)
        except codec.ContractError:
            return
        if description.get('node') != 'rogue':     # not its own forgery
            self.description = description
            self.received['descriptions'] += 1

    def spin(self, seconds: float):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            spin_once(self.node, timeout_sec=min(0.05, max(end - time.monotonic(), 0)))

    def wait_description(self):
        while self.description is None:
            spin_once(self.node, timeout_sec=0.05)
        return int(self.description['run_id'])

    def wait_matched(self, *publishers):
        while any(p.get_subscription_count() == 0 for p in publishers):
            spin_once(self.node, timeout_sec=0.05)

    def publish_forever(self, pairs):
        """``pairs``: [(publisher, payloads)]; cycles through every payload at ``self.rate``
        messages a second (0: as fast as the publisher goes)."""
        print('rogue: flooding', flush=True)
        cycles = [(p, itertools.cycle(payloads)) for p, payloads in pairs]
        start = time.monotonic()
        while True:
            if STOPPING.is_set():
                raise Stop
            for publisher, payloads in cycles:
                publisher.publish(next(payloads))
                self.sent += 1
            if self.rate:
                ahead = self.sent / self.rate - (time.monotonic() - start)
                if ahead > 0:
                    time.sleep(ahead)

    # --- behaviours ------------------------------------------------------------------------

    def flood_actions(self, kinds, oversized_rows: int):
        run_id = self.wait_description()
        pub = self.node.create_publisher(Int64MultiArray, contract.TOPIC_ACTION,
                                         contract.STREAM_QOS)
        payloads = action_payloads(kinds, run_id, np.random.default_rng(0),
                                   oversized_rows)
        self.wait_matched(pub)
        self.publish_forever([(pub, payloads)])

    def flood_inputs(self, kinds, oversized_rows: int):
        run_id = self.wait_description()
        states, rewards = input_payloads(kinds, run_id, np.random.default_rng(0),
                                         oversized_rows)
        state_pub = self.node.create_publisher(Float64MultiArray, contract.TOPIC_STATE,
                                               contract.STREAM_QOS)
        reward_pub = self.node.create_publisher(Float64MultiArray, contract.TOPIC_REWARD,
                                                contract.STREAM_QOS)
        self.wait_matched(state_pub, reward_pub)
        self.publish_forever([(state_pub, states), (reward_pub, rewards)])

    def forge_terminal(self):
        """Answers every real action at once with 'reward 1, terminated' for the ids it
        answers, in the real run: the agent must not take the bait for more than a step."""
        run_id = self.wait_description()
        reward_pub = self.node.create_publisher(Float64MultiArray, contract.TOPIC_REWARD,
                                                contract.STREAM_QOS)
        state_pub = self.node.create_publisher(Float64MultiArray, contract.TOPIC_STATE,
                                               contract.STREAM_QOS)

        def on_action(msg):
            try:
                batch = codec.decode_action(msg)
            except codec.ContractError:
                return
            if batch.run_id != run_id:
                return
            n = len(batch)
            step = batch.step_id + 1
            reward_pub.publish(codec.encode_reward_raw(make_reward_batch(
                batch.env_index, batch.episode_id, step, np.ones(n), np.ones(n, bool),
                np.zeros(n, bool), run_id, 0)))
            state_pub.publish(codec.encode_state_raw(make_state_batch(
                batch.env_index, batch.episode_id, step, np.zeros((n, 1)), run_id, 0)))
            self.answered += 1          # messages answered, as the agent counts refusals
        self.node.create_subscription(Int64MultiArray, contract.TOPIC_ACTION, on_action,
                                      contract.STREAM_QOS, raw=True)
        print('rogue: forging terminals', flush=True)
        while True:
            spin_once(self.node, timeout_sec=0.1)

    def forge_description(self):
        """Latches a description of another env (other spaces, a new run id) beside the
        real one, and publishes that run's states."""
        self.wait_description()
        real = self.description
        forged = dict(real, run_id=int(real['run_id']) ^ 0xABCDEF, node='rogue',
                      observation_space={'type': 'Discrete', 'n': 64},
                      action_space={'type': 'Discrete', 'n': 9}, num_envs=3)
        pub = self.node.create_publisher(String, contract.TOPIC_DESCRIPTION,
                                         contract.LATCHED_QOS)
        pub.publish(codec.encode_description(forged))
        state_pub = self.node.create_publisher(Float64MultiArray, contract.TOPIC_STATE,
                                               contract.STREAM_QOS)
        print(f'rogue: forged description {json.dumps({"run_id": forged["run_id"]})}',
              flush=True)
        while True:
            state_pub.publish(codec.encode_state_raw(make_state_batch(
                [0, 1, 2], 0, 0, [[5.0], [6.0], [7.0]], forged['run_id'], self.sent)))
            self.sent += 1
            self.spin(0.01)


    def flood_descriptions(self):
        """The issue's rogue_flood: descriptions of the real env that name this node itself,
        each with a new run id, as fast as one publisher goes."""
        self.wait_description()
        pub = self.node.create_publisher(String, contract.TOPIC_DESCRIPTION,
                                         contract.LATCHED_QOS)
        me = self.node.get_fully_qualified_name()
        self.publish_forever([(pub, [codec.encode_description(
            dict(self.description, run_id=run_id, node=me)) for run_id in range(1, 1001)])])


    def copy_descriptions(self):
        """The issue's copier: re-latches a copy (the same run id) of every new description
        of the real env, a restarted env's included."""
        pub = self.node.create_publisher(String, contract.TOPIC_DESCRIPTION,
                                         contract.LATCHED_QOS)
        copied = None
        print('rogue: copying descriptions', flush=True)
        while True:
            spin_once(self.node, timeout_sec=0.05)
            # (its own copies come back to it too: each run is copied once)
            if self.description is not None and self.description['run_id'] != copied:
                copied = self.description['run_id']
                pub.publish(codec.encode_description(self.description))
                self.sent += 1
                print(f'rogue: copied run {copied}', flush=True)

    def inject_actions(self):
        """The issue's action injector: answers every state of the real run at once with
        action 0, carrying the agent id it copied from the real agent's actions."""
        self.answer_states(self.wait_description(), 'injecting actions')

    def eavesdrop(self):
        """The issue's attacker from another host: counts the descriptions and states of the
        run it receives and answers every state at once with action 0, in the state's run and
        with the agent id of the real agent's actions (as inject-actions does)."""
        self.answer_states(None, 'eavesdropping')

    def answer_states(self, run_id: int | None, doing: str):
        """Answers every state at once with action 0 and the agent id copied from the real
        agent's actions: of run ``run_id`` once that id is known, or (None) of any run, with id
        0 until it is known. Counts the states answered in ``received``."""
        agent_id = []
        pub = self.node.create_publisher(Int64MultiArray, contract.TOPIC_ACTION,
                                         contract.STREAM_QOS)

        def on_action(msg):
            try:
                batch = codec.decode_action(msg)
            except codec.ContractError:
                return
            # (its own come back too: with id 0, or with the id already copied)
            if not agent_id and batch.agent_id != 0 and run_id in (None, batch.run_id):
                agent_id.append(batch.agent_id)

        def on_state(msg):
            try:
                batch = codec.decode_state(msg)
            except codec.ContractError:
                return
            if run_id is not None and (batch.run_id != run_id or not agent_id):
                return
            self.received['states'] += 1
            n = len(batch)
            pub.publish(codec.encode_action_raw(make_action_batch(
                batch.env_index, batch.episode_id, batch.step_id, np.zeros(n, int),
                batch.run_id, 0, agent_id[0] if agent_id else 0)))
            self.sent += 1
        self.node.create_subscription(Int64MultiArray, contract.TOPIC_ACTION, on_action,
                                      contract.STREAM_QOS, raw=True)
        self.node.create_subscription(Float64MultiArray, contract.TOPIC_STATE, on_state,
                                      contract.STREAM_QOS, raw=True)
        print(f'rogue: {doing}', flush=True)
        while True:
            spin_once(self.node, timeout_sec=0.1)

    def forge_stats(self):
        """The issue's forged monitoring: 1,000 successful evaluation episodes in one
        ``episode_stats`` message, and diagnostics under the env's and the agent's status names
        with counters of its own (999), ten times a second."""
        self.wait_description()
        stats_pub = self.node.create_publisher(Float64MultiArray, contract.TOPIC_EPISODE_STATS,
                                               contract.STATS_QOS)
        diagnostics_pub = self.node.create_publisher(DiagnosticArray, contract.TOPIC_DIAGNOSTICS,
                                                     contract.MONITOR_QOS)
        ns = self.node.get_namespace()
        rows = np.zeros((1000, len(contract.EPISODE_STATS_FIELDS)))
        rows[:, 1] = np.arange(1000)                  # episode ids
        rows[:, 2], rows[:, 3], rows[:, 4], rows[:, 5] = 1.0, 6, 1.0, 1   # won, evaluation
        statuses = [codec.encode_diagnostics(f'{contract.qualified(ns, node)}: {what}',
                                             {'rejected_foreign': 999, 'train_episodes': 999})
                    for node, what in (('env_node', 'action input'),
                                       ('agent_node', 'env input'))]
        self.wait_matched(stats_pub, diagnostics_pub)
        print('rogue: forging statistics', flush=True)
        while True:
            stats_pub.publish(codec.encode_episode_stats_raw(rows))
            for status in statuses:
                diagnostics_pub.publish(status)
            self.sent += 3
            self.spin(0.1)

    def poison_gradients(self):
        """The issue's A3C poisoner: well-formed gradients of the learner's current version,
        norm 462 (under the learner's accept bound), that push every state toward its worst
        action (by the exact Q of slippery FrozenLake 4x4), at ``self.rate`` a second. The
        namespace is the learner's."""
        from rl_agent_node.actor_critic import ActorCriticConfig, flatten, parameter_shapes
        from rl_agent_node.finite_horizon import _backup
        from rl_env_node.envs.frozen_lake import FrozenLakeConfig, make_frozen_lake, \
            tabular_model
        model = tabular_model(make_frozen_lake(FrozenLakeConfig()))
        value = np.zeros(model.n_states)
        for _ in range(100):
            q = _backup(model, value)
            value = q.max(axis=1)
        worst = q.argmin(axis=1)
        shapes = parameter_shapes(ActorCriticConfig(), model.n_states, model.n_actions)
        # Gradient descent on the learner: a negative gradient raises the worst action's logit.
        push = np.ones(shapes['w_policy'])
        push[np.arange(model.n_states), worst] = -3.0
        vector = flatten({'w_policy': push, 'w_value': np.zeros(shapes['w_value'])})
        vector *= 462.0 / np.linalg.norm(vector)
        versions = []
        self.node.create_subscription(
            Float64MultiArray, contract.TOPIC_A3C_PARAMETERS,
            lambda msg: versions.append(a3c_codec.decode_parameters(msg).version),
            contract.LATCHED_QOS)
        pub = self.node.create_publisher(Float64MultiArray, contract.TOPIC_A3C_GRADIENTS,
                                         contract.STREAM_QOS)
        while not versions:
            spin_once(self.node, timeout_sec=0.05)
        self.wait_matched(pub)
        print('rogue: poisoning', flush=True)
        start, worker_id = time.monotonic(), 0x5EED
        while True:
            pub.publish(a3c_codec.encode_gradient(versions[-1], 5, worker_id, vector))
            self.sent += 1
            ahead = self.sent / (self.rate or 200.0) - (time.monotonic() - start)
            spin_once(self.node, timeout_sec=max(ahead, 0.0))

    def fuzz(self, count: int, gradient_topic: str):
        """Sends ``count`` mutated messages of every kind (FUZZ_KINDS) as fast as it can,
        round robin: descriptions and models to the agent (as the node named like the env, so
        the agent decodes them), states and rewards to the agent, actions to the env,
        gradients to the learner (``gradient_topic``), episode statistics to whoever watches.
        Each mutates a valid message of the run: the real description, the env's latched
        model, the learner's current version and size. Then waits to be stopped."""
        run_id = self.wait_description()
        real = dict(self.description)
        model, parameters = [], []
        self.node.create_subscription(Float64MultiArray, contract.TOPIC_MODEL,
                                      lambda data: model.append(data),
                                      contract.LATCHED_READER_QOS, raw=True)
        self.node.create_subscription(
            Float64MultiArray, contract.qualified(gradient_topic.rsplit('/', 1)[0],
                                                  contract.TOPIC_A3C_PARAMETERS),
            lambda msg: parameters.append(a3c_codec.decode_parameters(msg)),
            contract.LATCHED_QOS)
        while not model or not parameters:
            spin_once(self.node, timeout_sec=0.05)
        learner = parameters[-1]
        stats = np.array([[0, 3, 1.0, 7, 0.5, 0, 0.1], [1, 4, 0.0, 100, 0.25, 1, 0.0]])
        templates = {
            'description': real, 'model': model[0],
            'state': codec.encode_state_raw(make_state_batch([0], 0, 1, [[0.0]], run_id, 0)),
            'reward': codec.encode_reward_raw(make_reward_batch([0], 0, 1, [1.0], [True],
                                                                [False], run_id, 0)),
            'action': codec.encode_action_raw(make_action_batch([0], 0, 1, 0, run_id, 0, 7)),
            'gradient': serialize_message(a3c_codec.encode_gradient(
                learner.version, 5, 7, np.full(learner.vector.size, 0.01))),
            'episode_stats': codec.encode_episode_stats_raw(stats)}
        payloads = fuzz_payloads(templates, count, np.random.default_rng(25))
        # Deep enough that a latched writer keeps every message until its readers have it
        # (contract.LATCHED_QOS keeps one: the next would replace one not yet delivered).
        latched = contract.LATCHED_QOS
        latched = type(latched)(history=latched.history, depth=1000,
                                reliability=latched.reliability, durability=latched.durability)
        topics = {'description': (String, contract.TOPIC_DESCRIPTION, latched),
                  'model': (Float64MultiArray, contract.TOPIC_MODEL, latched),
                  'state': (Float64MultiArray, contract.TOPIC_STATE, contract.STREAM_QOS),
                  'reward': (Float64MultiArray, contract.TOPIC_REWARD, contract.STREAM_QOS),
                  'action': (Int64MultiArray, contract.TOPIC_ACTION, contract.STREAM_QOS),
                  'gradient': (Float64MultiArray, gradient_topic, contract.STREAM_QOS),
                  'episode_stats': (Float64MultiArray, contract.TOPIC_EPISODE_STATS,
                                    contract.STATS_QOS)}
        publishers = {kind: self.node.create_publisher(*topics[kind]) for kind in FUZZ_KINDS}
        self.wait_matched(*publishers.values())
        print(f'rogue: fuzzing {count} x {len(FUZZ_KINDS)}', flush=True)
        start = time.monotonic()
        for i in range(count):
            for kind in FUZZ_KINDS:
                publishers[kind].publish(payloads[kind][i])
                self.sent += 1
            if STOPPING.is_set():
                raise Stop
        sending = time.monotonic() - start
        self.wait_delivered(5.0)
        print(f'rogue: fuzzed {self.sent} in {sending:.1f} s (delivered after '
              f'{time.monotonic() - start:.1f} s)', flush=True)
        while True:
            spin_once(self.node, timeout_sec=0.1)


def main(argv=None) -> int:
    p = argparse.ArgumentParser()
    p.add_argument('namespace')
    p.add_argument('behaviour', choices=('flood-actions', 'flood-inputs', 'forge-terminal',
                                         'forge-description', 'flood-descriptions',
                                         'copy-descriptions', 'inject-actions', 'eavesdrop',
                                         'forge-stats', 'poison-gradients', 'fuzz'))
    p.add_argument('--kinds', help='comma-separated; default: every kind of the flood '
                   f'(flood-actions: {",".join(ACTION_KINDS)}; flood-inputs: '
                   f'{",".join(INPUT_KINDS)})')
    p.add_argument('--oversized-rows', type=int, default=OVERSIZED_ROWS,
                   help='rows of the oversized messages')
    p.add_argument('--name', default='rogue', help='the rogue node\'s name')
    p.add_argument('--count', type=int, default=1500, help='fuzz: messages of each kind')
    p.add_argument('--gradients', default='/a3c/a3c_gradients',
                   help='fuzz: the A3C learner\'s gradient topic')
    p.add_argument('--rate', type=float, default=0.0,
                   help='messages a second to flood with (0: as fast as one publisher goes)')
    args = p.parse_args(argv)
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, _stop)
    rogue = Rogue(args.namespace, args.name)
    rogue.rate = args.rate
    start = time.monotonic()
    try:
        if args.behaviour == 'flood-actions':
            rogue.flood_actions((args.kinds or ','.join(ACTION_KINDS)).split(','),
                                args.oversized_rows)
        elif args.behaviour == 'flood-inputs':
            rogue.flood_inputs((args.kinds or ','.join(INPUT_KINDS)).split(','),
                               args.oversized_rows)
        elif args.behaviour == 'forge-terminal':
            rogue.forge_terminal()
        elif args.behaviour == 'flood-descriptions':
            rogue.flood_descriptions()
        elif args.behaviour == 'copy-descriptions':
            rogue.copy_descriptions()
        elif args.behaviour == 'inject-actions':
            rogue.inject_actions()
        elif args.behaviour == 'eavesdrop':
            rogue.eavesdrop()
        elif args.behaviour == 'forge-stats':
            rogue.forge_stats()
        elif args.behaviour == 'poison-gradients':
            rogue.poison_gradients()
        elif args.behaviour == 'fuzz':
            rogue.fuzz(args.count, args.gradients)
        else:
            rogue.forge_description()
    except Stop:
        pass
    seconds = time.monotonic() - start
    rogue.wait_delivered()
    print(f'rogue: received {rogue.received["descriptions"]} descriptions '
          f'{rogue.received["states"]} states', flush=True)
    print(f'rogue: sent {rogue.sent} answered {rogue.answered} in {seconds:.1f} s', flush=True)
    rogue.node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
