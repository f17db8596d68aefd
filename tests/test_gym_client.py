"""The Gymnasium API over ROS (rl_gym): RosEnv and RosVectorEnv against real env node
processes: the same run as the env made in process, Gymnasium's own checker, and clear errors
for everything that can go wrong on the way (no env node, an action outside the space, the env
node stopping or restarting mid-episode), with nothing left behind by close()."""
import threading
import time

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.vector import AutoresetMode
from std_msgs.msg import Float64MultiArray

import rl_gym  # noqa: F401 - registers rl_ros2/RosEnv-v0
from rl_gym.envs import RosEnv, RosVectorEnv
from rl_gym.ros_link import EnvNodeLost, EnvNodeNotFound, EnvNodeRestarted, RosEnvError
from rl_msgs_py import codec, contract

ENV_STATUS = 'env_node: action input'


def fixed_actions(n_actions: int, steps: int, num_envs: int, seed: int = 7) -> np.ndarray:
    return np.random.default_rng(seed).integers(n_actions, size=(steps, num_envs))


def rollout(envs, actions: np.ndarray, seed: int) -> dict:
    """Observations, rewards, terminations, truncations and final observations of a vector
    env stepped with ``actions`` after ``reset(seed=seed)``."""
    obs, _ = envs.reset(seed=seed)
    out = {'obs': [np.array(obs)], 'reward': [], 'terminated': [], 'truncated': [], 'final': []}
    for a in actions:
        obs, reward, terminated, truncated, info = envs.step(a)
        out['obs'].append(np.array(obs))
        out['reward'].append(np.array(reward, dtype=np.float64))
        out['terminated'].append(np.array(terminated))
        out['truncated'].append(np.array(truncated))
        mask = info.get('_final_obs', np.zeros(len(a), dtype=bool))
        out['final'].append([np.array(info['final_obs'][i]) for i in np.flatnonzero(mask)])
    return out


def assert_same_run(ros: dict, local: dict) -> None:
    for key in ('obs', 'reward', 'terminated', 'truncated'):
        assert len(ros[key]) == len(local[key])
        for step, (a, b) in enumerate(zip(ros[key], local[key])):
            np.testing.assert_array_equal(a, b, err_msg=f'{key} at step {step}')
    for step, (a, b) in enumerate(zip(ros['final'], local['final'])):
        assert len(a) == len(b), f'final observations at step {step}'
        for x, y in zip(a, b):
            np.testing.assert_array_equal(x, y, err_msg=f'final observation at step {step}')


def sync_vector_env(env_id: str, num_envs: int, **kwargs):
    return gym.make_vec(env_id, num_envs=num_envs, vectorization_mode='sync',
                        vector_kwargs={'autoreset_mode': AutoresetMode.SAME_STEP}, **kwargs)


class NextStepAsSameStep:
    """A one-env vector env with next-step autoreset (CartPole's vector entry point) seen with
    same-step autoreset: an ended episode's reset is the next step's first draw, made here in
    the ending step, as the env node does (rl_env_node.envs.gym_env.CartPoleRows)."""

    def __init__(self, envs):
        assert envs.num_envs == 1
        self.envs, self.action_space = envs, envs.action_space

    def reset(self, seed=None):
        return self.envs.reset(seed=seed)

    def step(self, actions):
        obs, reward, terminated, truncated, info = self.envs.step(actions)
        if terminated[0] or truncated[0]:
            first, _, _, _, _ = self.envs.step(actions)     # the reset step: no transition
            info = {'final_obs': np.array([obs[0]], dtype=object), '_final_obs': np.array([True])}
            obs = first
        return obs, reward, terminated, truncated, info

    def close(self):
        self.envs.close()


# (env node parameters, the same env in process, steps): Gymnasium's own vector envs with
# the env node's seeds; the last is CartPole's vector entry point (one env: the env node's
# same-step autoreset makes its next step's reset draw in the ending step).
EXACT_RUNS = {
    'FrozenLake-v1': ({'num_envs': 4}, lambda: sync_vector_env(
        'FrozenLake-v1', 4, is_slippery=True, max_episode_steps=100), 300),
    # A 30-step limit: random walks end there, if not at the goal.
    'CliffWalking-v1': ({'env_id': 'CliffWalking-v1', 'num_envs': 3, 'max_episode_steps': 30},
                        lambda: sync_vector_env('CliffWalking-v1', 3, max_episode_steps=30),
                        200),
    'CartPole-v1 sync': ({'env_id': 'CartPole-v1', 'num_envs': 4, 'vectorization': 'sync'},
                         lambda: sync_vector_env('CartPole-v1', 4), 300),
    'CartPole-v1 vector entry point': (
        {'env_id': 'CartPole-v1', 'num_envs': 1}, lambda: NextStepAsSameStep(gym.make_vec(
            'CartPole-v1', num_envs=1, vectorization_mode='vector_entry_point')), 300),
    'Pendulum-v1': ({'env_id': 'Pendulum-v1', 'num_envs': 2, 'max_episode_steps': 50},
                    lambda: sync_vector_env('Pendulum-v1', 2, max_episode_steps=50), 120),
}


@pytest.mark.parametrize('name', list(EXACT_RUNS))
def test_ros_vector_env_steps_exactly_as_the_env_in_process(run_harness, name):
    """An env node and RosVectorEnv (gym.make_vec) against the same env made in process with
    the same seeds, stepped with the same actions: the same observations, rewards,
    terminations, truncations and final observations at every step."""
    parameters, make_local, steps = EXACT_RUNS[name]
    seed, num_envs = 3, parameters['num_envs']
    ns = '/gym_exact_' + ''.join(c if c.isalnum() else '_' for c in name)
    run_harness.start_env(namespace=ns, parameters=dict(parameters, seed=seed))
    local_envs = make_local()
    local_envs.action_space.seed(7)
    actions = [local_envs.action_space.sample() for _ in range(steps)]
    envs = gym.make_vec('rl_ros2/RosEnv-v0', num_envs=num_envs, namespace=ns, timeout=30.0)
    try:
        assert envs.metadata['autoreset_mode'] is AutoresetMode.SAME_STEP
        assert envs.action_space == local_envs.action_space
        ros = rollout(envs, actions, seed)
    finally:
        envs.close()
    local = rollout(local_envs, actions, seed)
    local_envs.close()
    assert sum(len(f) for f in local['final']) >= 2    # episodes ended, and were compared
    assert_same_run(ros, local)


def client_threads() -> set:
    return {t for t in threading.enumerate() if t is not threading.main_thread()}


def test_ros_env_passes_gymnasiums_env_checker(run_harness):
    """gym.make('rl_ros2/RosEnv-v0') on a one-env FrozenLake node: check_env (spaces, seeded
    and unseeded resets, steps, returned data not reused, close twice), and an episode to its
    end, whose next episode reset() takes as the env began it (same-step autoreset)."""
    ns = '/gym_check'
    run_harness.start_env(namespace=ns, parameters={'seed': 5})
    env = gym.make('rl_ros2/RosEnv-v0', namespace=ns, timeout=30.0)
    try:
        check_env(env.unwrapped)
        obs, _ = env.reset()
        assert obs in env.observation_space and isinstance(obs, np.integer)
        client = env.unwrapped._session.client
        episode = int(client.episode[0])
        steps, done = 0, False
        while not done:
            obs, reward, terminated, truncated, _ = env.step(env.action_space.sample())
            assert obs in env.observation_space
            done, steps = terminated or truncated, steps + 1
        assert steps <= 100
        obs, _ = env.reset()          # the episode the env began: no reset service call
        assert obs == 0 and int(client.episode[0]) == episode + 1
        env.step(0)
        assert int(client.episode[0]) == episode + 1
    finally:
        env.close()


def test_no_env_node_is_a_clear_error_and_nothing_is_left(ros_domain):
    before = client_threads()
    start = time.monotonic()
    with pytest.raises(EnvNodeNotFound, match='no env node /nobody/env_node within 1 s'):
        gym.make('rl_ros2/RosEnv-v0', namespace='/nobody', timeout=1.0)
    assert time.monotonic() - start < 10
    assert client_threads() <= before


def test_actions_outside_the_space_are_refused_before_they_are_sent(run_harness):
    ns = '/gym_range'
    run_harness.start_env(namespace=ns, parameters={'num_envs': 2})
    monitor = run_harness.monitor(ns)
    envs = RosVectorEnv(num_envs=2, namespace=ns, timeout=30.0)
    try:
        envs.reset()
        for bad in ([0, 4], [-1, 0], [0.5, 1]):
            with pytest.raises(ValueError, match='outside the action space'):
                envs.step(np.array(bad))
        with pytest.raises(ValueError, match='do not fit the action space'):
            envs.step(np.array([0]))
        envs.step(np.array([1, 2]))         # the run goes on
        assert monitor.spin_until(lambda: monitor.counter(ENV_STATUS, 'steps') >= 2, 10)
        assert monitor.counter(ENV_STATUS, 'rejected_out_of_range') == 0
        with pytest.raises(RosEnvError, match='serves 2 env'):
            RosEnv(namespace=ns, timeout=30.0)
        with pytest.raises(RosEnvError, match='num_envs=3 asks for 3: use num_envs=2'):
            RosVectorEnv(num_envs=3, namespace=ns, timeout=30.0)
    finally:
        envs.close()


def test_close_leaves_no_thread_and_no_node(run_harness):
    ns = '/gym_close'
    run_harness.start_env(namespace=ns, parameters={'num_envs': 3})
    monitor = run_harness.monitor(ns)
    before = client_threads()
    envs = RosVectorEnv(num_envs=3, namespace=ns, timeout=30.0)
    name = envs._session.link.node.get_name()
    envs.reset()
    envs.step(np.zeros(3, dtype=np.int64))

    def nodes():
        return {n for n, _ in monitor.get_node_names_and_namespaces()}
    assert monitor.spin_until(lambda: name in nodes(), 10)
    envs.close()
    envs.close()                          # twice is fine
    assert client_threads() <= before
    assert monitor.spin_until(lambda: name not in nodes(), 10), nodes()


def test_env_node_stopping_and_restarting_mid_episode(run_harness):
    """Stopped mid-episode: the waiting step raises EnvNodeLost (never hangs). Restarted
    (a new process, a new run): reset() follows the new run, whose first episodes are seeded
    as a fresh env node's are; a step before that reset raises EnvNodeRestarted."""
    ns = '/gym_restart'
    env_node = run_harness.start_env(namespace=ns, parameters={'seed': 2, 'num_envs': 2})
    envs = RosVectorEnv(num_envs=2, namespace=ns, timeout=30.0)
    try:
        envs.reset()
        envs.step(np.array([1, 1]))
        first_run = envs._session.description['run_id']
        env_node.stop()
        with pytest.raises(EnvNodeLost, match='left the graph'):
            for _ in range(1000):                 # until the client sees it gone
                envs.step(np.array([1, 1]))
        run_harness.start_env(namespace=ns, parameters={'seed': 2, 'num_envs': 2})
        deadline = time.monotonic() + 60
        while True:        # lost until the new env node is in the graph, then restarted
            assert time.monotonic() < deadline
            try:
                envs.step(np.array([1, 1]))
            except EnvNodeLost:
                time.sleep(0.1)
            except EnvNodeRestarted as exc:
                assert 'call reset()' in str(exc) or 'reset() starts' in str(exc)
                break
        obs, _ = envs.reset()
        assert envs._session.description['run_id'] != first_run
        np.testing.assert_array_equal(obs, [0, 0])
        obs, reward, terminated, truncated, _ = envs.step(np.array([2, 2]))
        assert obs in envs.observation_space
    finally:
        envs.close()


def test_a_run_driven_by_the_client_is_recorded_and_analysed(run_harness, tmp_path):
    """Recorder, env node, then a Gymnasium loop on RosVectorEnv: the bag holds every step
    (the env's step counter's worth of action rows), the client's episode statistics are the
    episodes the rewards end, and rl_bag's info and analyze read it like any other run."""
    import subprocess
    import sys

    from rl_bag.launch import Recording
    from rl_bag.reader import Bag

    ns, num_envs, steps = '/gym_rec', 4, 200
    recording = Recording(str(tmp_path), name='gym_run', namespace=ns, ready_dir=str(tmp_path))
    recorder = run_harness.launch.start('recorder', recording.command())
    monitor = run_harness.monitor(ns)
    # The run monitor takes statistics from the agent node only; the client is another node.
    stats_out = []
    monitor.create_subscription(Float64MultiArray, contract.TOPIC_EPISODE_STATS,
                                lambda m: stats_out.extend(codec.decode_episode_stats(m)),
                                contract.STATS_QOS)
    assert monitor.spin_until(lambda: recording.matched(()) or recorder.poll() is not None, 60)
    run_harness.start_env(namespace=ns, parameters={'seed': 1, 'num_envs': num_envs})
    assert monitor.spin_until(lambda: recording.matched(('state', 'reward', 'description'),
                                                        nodes=('env_node',)), 60)
    envs = RosVectorEnv(num_envs=num_envs, namespace=ns, timeout=30.0)
    ended = 0
    try:
        envs.reset(seed=1)
        # The client's action publisher has matched the recorder's reader; until the recorder
        # has matched it too (discovery is asymmetric), the first actions would miss the bag.
        assert monitor.spin_until(lambda: recording.matched(('action',)), 60)
        for a in fixed_actions(4, steps, num_envs):
            _, _, terminated, truncated, _ = envs.step(a)
            ended += int((terminated | truncated).sum())
    finally:
        envs.close()
    assert ended > 0
    assert monitor.spin_until(lambda: len(stats_out) >= ended, 10)
    for proc in list(run_harness.processes):
        if proc is not recorder:
            assert proc.stop() == 0
    assert recorder.stop() == 0, run_harness.log(recorder)

    bag = Bag(recording.bag_dir)
    actions, rewards, stats = set(), set(), []     # ids: a republish or a resend is a copy
    for message in bag.messages():
        leaf = message.topic.rsplit('/', 1)[-1]
        if leaf == 'action':
            b = codec.decode_action(bytes(message.data))
            actions |= set(zip(b.env_index.tolist(), b.episode_id.tolist(), b.step_id.tolist()))
        elif leaf == 'reward':
            b = codec.decode_reward(bytes(message.data))
            rewards |= set(zip(b.env_index.tolist(), b.episode_id.tolist(),
                               (b.step_id - 1).tolist()))
        elif leaf == 'episode_stats':
            stats += codec.decode_episode_stats(bytes(message.data))
    assert len(actions) == steps * num_envs and actions == rewards
    assert len(stats) == ended
    info = subprocess.run([sys.executable, '-m', 'rl_bag.bag_cli', 'info', recording.bag_dir],
                          capture_output=True, text=True, timeout=120)
    assert info.returncode == 0, info.stderr
    assert f'{ns}/action' in info.stdout
    out = tmp_path / 'analysis'
    analysis = subprocess.run([sys.executable, '-m', 'rl_bag.bag_cli', 'analyze',
                               recording.bag_dir, '-o', str(out)],
                              capture_output=True, text=True, timeout=300)
    assert analysis.returncode == 0, analysis.stderr
    assert f'{ended}' in analysis.stdout, analysis.stdout
