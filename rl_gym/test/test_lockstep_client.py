"""The client side of the protocol against the env node's own server, without ROS: the same
run as Gymnasium's SyncVectorEnv, resends on a repeated state, rows in either order, and a
reset made by someone else told apart from an episode's end."""
import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode

from rl_env_node.env_server import EnvServer
from rl_env_node.envs.frozen_lake import FrozenLakeConfig, make_frozen_lake_vector
from rl_gym.lockstep_client import LockstepClient

RUN, AGENT, N, SEED = 11, 5, 4, 3


def pair():
    server = EnvServer(make_frozen_lake_vector(FrozenLakeConfig(), N), SEED, RUN)
    return server, LockstepClient(RUN, N, 1, AGENT)


def feed(client, outputs, states_first: bool = False) -> None:
    for out in outputs:
        parts = [('state', out.state), ('reward', out.reward)]
        for kind, batch in (parts if states_first else parts[::-1]):
            if batch is not None:
                (client.on_state if kind == 'state' else client.on_reward)(batch)


def test_the_client_steps_the_env_servers_run_as_gymnasium_does():
    server, client = pair()
    client.start_reset()
    feed(client, server.start())
    assert client.reset_ready()
    obs = client.take_reset()[:, 0].astype(int)
    local = gym.make_vec('FrozenLake-v1', num_envs=N, vectorization_mode='sync',
                         vector_kwargs={'autoreset_mode': AutoresetMode.SAME_STEP},
                         max_episode_steps=100)
    local_obs, _ = local.reset(seed=SEED)
    np.testing.assert_array_equal(obs, local_obs)
    rng = np.random.default_rng(0)
    ended = 0
    for step in range(300):
        actions = rng.integers(4, size=N)
        outputs = server.on_action(client.answer(actions))
        feed(client, outputs, states_first=step % 2 == 1)   # DDS may deliver either first
        assert client.step_ready() and not client.reset_elsewhere
        out = client.take_step()
        local_obs, reward, terminated, truncated, info = local.step(actions)
        np.testing.assert_array_equal(out.observation[:, 0], local_obs)
        np.testing.assert_array_equal(out.reward, reward)
        np.testing.assert_array_equal(out.terminated, terminated)
        np.testing.assert_array_equal(out.truncated, truncated)
        if out.ended.any():
            ended += int(out.ended.sum())
            np.testing.assert_array_equal(out.final_observation[out.ended, 0],
                                          np.stack(info['final_obs'][info['_final_obs']]))
            assert (out.ended_length >= 1).all()
    assert ended >= 10


def test_a_repeated_state_is_answered_again_and_a_reset_elsewhere_is_told():
    server, client = pair()
    client.start_reset()
    feed(client, server.start())
    client.take_reset()
    answer = client.answer(np.zeros(N, dtype=np.int64))
    # The env did not get the answer: its republished states make the client resend it.
    server.clock = lambda: 1e9
    feed(client, server.stalled())
    resend = client.take_resend()
    assert resend is not None and resend.env_index.tolist() == list(range(N))
    np.testing.assert_array_equal(resend.action, answer.action)
    assert client.take_resend() is None and not client.step_ready()
    # Someone calls the env's reset: new episodes begin, no final rows come.
    feed(client, server.reset())
    assert client.reset_elsewhere and not client.step_ready()
    client.start_reset()
    assert client.reset_ready()
    assert (client.take_reset()[:, 0] == 0).all() and (client.episode == 1).all()
