"""``RosEnv`` (a ``gymnasium.Env``) and ``RosVectorEnv`` (a ``gymnasium.vector.VectorEnv``):
a running env node, driven through the contract's topics.

    import gymnasium as gym, rl_gym
    env = gym.make('rl_ros2/RosEnv-v0', namespace='/lab1')              # 1 env
    envs = gym.make_vec('rl_ros2/RosEnv-v0', num_envs=16, namespace='/lab1')

Both attach to the env node ``<namespace>/env_node`` (``env_node=`` names another), read the
spaces from its latched description and step in lock-step: ``step`` publishes one action
message for every env and returns once every env's reward and next state are in. The env node
resets an ended episode in the same step (the contract's same-step autoreset, Gymnasium's
``AutoresetMode.SAME_STEP``): ``RosVectorEnv.step`` returns the next episode's first
observation there, the final one in ``infos['final_obs']``; ``RosEnv.reset()`` after an
episode's end takes the next episode the env has already begun.

Seeds are the env node's: env i's first episode is seeded with the node's ``seed`` + i, the
episodes after it continue each env's random stream, as ``reset()`` without a seed does in
Gymnasium. ``reset(seed=...)`` seeds the client's own generator (``np_random``, used by
``action_space.sample()`` here) and cannot reseed the env node, hence the spec's
``nondeterministic=True``.
"""
from __future__ import annotations

import secrets
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from rl_agent_node.agent_server import AgentCore
from rl_gym.lockstep_client import LockstepClient
from rl_gym.ros_link import EnvNodeRestarted, RosEnvError, RosLink
from rl_msgs_py import contract
from rl_msgs_py import spaces as space_json
from rl_msgs_py.errors import ContractError


def description_spaces(description: dict) -> tuple[spaces.Space, spaces.Space]:
    """The observation and action spaces of one env, rebuilt from the description's JSON form
    (rl_msgs_py.spaces)."""
    try:
        return (space_json.from_json(description['observation_space']),
                space_json.from_json(description['action_space']))
    except ContractError as exc:
        raise RosEnvError(f'{description.get("env_id")}: a space the client cannot rebuild: '
                          f'{exc}') from None


def action_rows(body: dict, actions, num: int | None) -> np.ndarray:
    """The action rows (num, k) of ``actions`` (a batch of ``num``, or one with ``num`` None),
    refused with a ValueError before anything is sent when they are not in the space: the
    check the env node makes of every row (rl_msgs_py.spaces.contains)."""
    if body['type'] == 'Discrete':   # one whole number in range per row: checked here at once
        rows = np.asarray(actions)
        if rows.dtype.kind in 'iu' and rows.shape == ((num,) if num else ()):
            low = body.get('start', 0)
            if ((rows >= low) & (rows < low + body['n'])).all():
                return rows.reshape(num or 1, 1)
    try:
        rows = space_json.flatten(body, actions, num)
        rows = rows.reshape(num or 1, space_json.flat_size(body))
    except (ValueError, TypeError, KeyError, IndexError) as exc:
        raise ValueError(f'{"actions" if num else "action"} {actions!r:.200} do not fit the '
                         f'action space {space_json.describe(body)}: {exc}; not sent') from None
    ok = space_json.contains(body, rows)
    if not ok.all():
        raise ValueError(f'{"actions" if num else "action"} {actions!r:.200} outside the action '
                         f'space {space_json.describe(body)} (env(s) '
                         f'{np.flatnonzero(~ok).tolist()[:8]}): not sent')
    return rows


# Episodes in the running success rate of the statistics (the agent node's default).
STATS_WINDOW = 100


class _OutsideLearner:
    """The learner is the caller's, outside: nothing to decay, no exploration rate known
    (the statistics' epsilon is 0)."""

    epsilon = None

    def end_episodes(self, rows) -> None:
        pass


class _Session:
    """The link, the lock-step client and the spaces of one env node's run: what RosEnv
    and RosVectorEnv share."""

    def __init__(self, namespace: str, env_node: str, timeout: float, num_envs: int | None):
        self.agent_id = secrets.randbits(contract.RUN_ID_BITS)
        self.client: LockstepClient | None = None
        self.unfit: str | None = None        # why the run followed cannot be served
        self.started = False
        # The statistics of finished episodes, computed as an agent node's are.
        self.core = AgentCore(_OutsideLearner(), STATS_WINDOW)
        self.link = RosLink(namespace, env_node, timeout=timeout)
        try:
            self.link.on_run = self._on_run
            description = self.link.attach()
            served = int(description['num_envs'])
            if num_envs is not None and num_envs != served:
                raise RosEnvError(f'{self.link.env_node} serves {served} env(s); '
                                  f'num_envs={num_envs} asks for {num_envs}: use '
                                  f'num_envs={served}' + (' or RosEnv' if served == 1 else ''))
            if self.unfit:
                raise RosEnvError(self.unfit)
            self.link.restarted = False
        except BaseException:
            self.link.close()
            raise

    @property
    def description(self) -> dict:
        return self.link.description

    def _on_run(self, description: dict) -> None:
        """A run followed (the first, or a restarted env's, before its first states come):
        its own lock-step client, if it has the spaces and envs of the first."""
        try:
            found = description_spaces(description)
        except RosEnvError as exc:
            self.unfit = str(exc)
            return
        if self.client is None:
            self.single_observation_space, self.single_action_space = found
        elif found != (self.single_observation_space, self.single_action_space) \
                or int(description['num_envs']) != self.client.num_envs:
            self.unfit = (f'{self.link.env_node} restarted with other spaces or env count '
                          f'({description.get("env_id")} x{description["num_envs"]}); '
                          f'make a new env for it')
            return
        self.unfit = None
        self.observation_json = description['observation_space']
        self.action_json = description['action_space']
        self.client = LockstepClient(description['run_id'], description['num_envs'],
                                     description.get('observation_size', 1), self.agent_id)
        self.link.on_state, self.link.on_reward = self.client.on_state, self.client.on_reward
        self.started = False

    def reset(self, take_begun: bool) -> np.ndarray:
        """Every env's first observation (rows). ``take_begun``: episodes the env has begun
        already and nobody answered (after an episode's end) are taken as they are."""
        if self.link.restarted:
            if self.unfit:
                raise RosEnvError(self.unfit)
            self.link.restarted = False
        client = self.client
        if take_begun and self.started and client.at_episode_start():
            return client.observation.copy()
        client.start_reset()
        if not self.started:
            # The first reset of a run: on a fresh env node it starts the episodes (seeded
            # with its seed + i); a run that started by itself (start: auto, matched with the
            # action publisher of a client before us) is taken as it is.
            if not client.fresh_episodes():
                self.link.call_reset('the first episodes')
        else:
            self.link.call_reset('new episodes')
        self.link.spin_until(client.reset_ready, None,
                             "the first states of the episodes the reset started")
        self.link.ensure_action_publisher()
        self.started = True
        return client.take_reset()

    def step(self, actions: np.ndarray):
        """One step of every env with ``actions``, the (n, k) action rows."""
        if self.link.restarted:
            raise EnvNodeRestarted(f'{self.link.env_node} restarted since the last step: '
                                   f'call reset() to follow the new run')
        client = self.client
        if not self.started:
            raise gym.error.ResetNeeded('reset() before step()')
        if not self.link.continuous:        # whole numbers, checked: int64 rows
            actions = actions.astype(np.int64)
        self.link.publish_actions(client.answer(actions[:, 0] if actions.shape[1] == 1
                                                else actions))

        def done() -> bool:
            resend = client.take_resend()
            if resend is not None:
                self.link.publish_actions(resend)
            if client.reset_elsewhere:
                raise RosEnvError(f'{self.link.env_node}: the episodes were reset by another '
                                  f'caller of its reset service during a step; reset() takes '
                                  f'the new episodes')
            return client.step_ready()
        self.link.spin_until(done, None, client.waiting_for)
        out = client.take_step()
        rows = None
        if out.ended.any():
            rows = self.core.finish(np.flatnonzero(out.ended), out.ended_episode,
                                    out.ended_return, out.ended_length,
                                    np.zeros(out.ended_episode.shape[0], dtype=bool))
        self.link.publish_episode_stats(rows)
        return out

    def close(self) -> None:
        self.link.close()


class RosVectorEnv(VectorEnv):
    """The ``num_envs`` envs of the env node in ``namespace``, as one Gymnasium vector env."""

    metadata = {'autoreset_mode': AutoresetMode.SAME_STEP, 'render_modes': []}

    def __init__(self, num_envs: int | None = None, namespace: str = '/',
                 env_node: str = 'env_node', timeout: float = 10.0, **kwargs: Any):
        if kwargs:
            raise TypeError(f'RosVectorEnv: unknown arguments {sorted(kwargs)} (the env '
                            f'node\'s parameters are set where it is started)')
        self._session = _Session(namespace, env_node, timeout, num_envs)
        s = self._session
        self.num_envs = s.client.num_envs
        self.single_observation_space = s.single_observation_space
        self.single_action_space = s.single_action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.render_mode = None
        self.description = s.description

    def reset(self, *, seed: int | list[int] | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is not None:
            self.action_space.seed(seed)
        rows = self._session.reset(take_begun=False)
        return space_json.unflatten(self._session.observation_json, rows, batched=True), {}

    def step(self, actions):
        s = self._session
        out = s.step(action_rows(s.action_json, actions, self.num_envs))
        infos: dict = {}
        if out.ended.any():
            final = np.empty(self.num_envs, dtype=object)
            for i in np.flatnonzero(out.ended):
                final[i] = space_json.unflatten(s.observation_json, out.final_observation[i])
            infos = {'final_obs': final, '_final_obs': out.ended.copy(),
                     'final_info': np.array([{} for _ in range(self.num_envs)], dtype=object),
                     '_final_info': out.ended.copy()}
        return (space_json.unflatten(s.observation_json, out.observation, batched=True),
                out.reward.astype(np.float64),
                out.terminated.copy(), out.truncated.copy(), infos)

    def close_extras(self, **kwargs: Any) -> None:
        self._session.close()


class RosEnv(gym.Env):
    """The one env of the env node in ``namespace`` (started with ``num_envs`` 1)."""

    metadata = {'render_modes': []}

    def __init__(self, namespace: str = '/', env_node: str = 'env_node',
                 timeout: float = 10.0):
        self._session = _Session(namespace, env_node, timeout, None)
        if self._session.client.num_envs != 1:
            served = self._session.client.num_envs
            self._session.close()
            raise RosEnvError(f'the env node in {namespace} serves {served} envs: use '
                              f"gym.make_vec('rl_ros2/RosEnv-v0', num_envs={served}, "
                              f'namespace={namespace!r})')
        self.observation_space = self._session.single_observation_space
        self.action_space = self._session.single_action_space
        self.description = self._session.description
        self._ended = False

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is not None:
            self.action_space.seed(seed)
        rows = self._session.reset(take_begun=self._ended)
        self._ended = False
        return space_json.unflatten(self._session.observation_json, rows[0]), {}

    def step(self, action):
        s = self._session
        out = s.step(action_rows(s.action_json, action, None))
        self._ended = bool(out.ended[0])
        observation = space_json.unflatten(s.observation_json, out.final_observation[0])
        return (observation, float(out.reward[0]), bool(out.terminated[0]),
                bool(out.truncated[0]), {})

    def close(self) -> None:
        session = getattr(self, '_session', None)
        if session is not None:
            session.close()
