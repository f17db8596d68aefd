"""Any environment of Gymnasium's registry, served by rows (the generic env path).

``env_id`` is any registered id, or ``module:EnvName-v0``, which imports ``module`` first (where
a user's code registers its env). A ``module:`` id always takes this path, so
``gymnasium.envs.toy_text:FrozenLake-v1`` serves FrozenLake through it rather than through our
vector FrozenLake (a test holds the two to the same rows).

Vectorization: the env's own vector entry point where it has one we can step by rows with
same-step autoreset (CartPole), else the N envs of Gymnasium's ``SyncVectorEnv`` stepped row by
row exactly as ``SyncVectorEnv`` in ``SAME_STEP`` autoreset mode steps them (env i reset with
seed + i, an ended episode reset within its step without a seed). Step limits and truncation are
Gymnasium's ``TimeLimit``: the spec's ``max_episode_steps`` unless the parameter overrides it.

Observations and actions travel as rows (rl_msgs_py.spaces): ``reset`` and ``step_rows`` return
(rows, k) float64 observation rows; ``step_rows`` takes (rows,) or (rows, m) action rows.
"""
from __future__ import annotations

import importlib
import json
from dataclasses import dataclass

import gymnasium as gym
import numpy as np
import yaml
from gymnasium.vector import AutoresetMode

from rl_core.config import ConfigError, ValidatedConfig, param
from rl_core.tabular_model import TabularModel
from rl_msgs_py import spaces

VECTORIZATION = ('auto', 'sync', 'async')


@dataclass(frozen=True)
class GymConfig(ValidatedConfig):
    env_kwargs: str = param(
        '{}', 'Keyword arguments of gym.make for env_id: a JSON or YAML mapping, e.g. '
              '\'{"map_name": "8x8", "is_slippery": false}\'.')
    max_episode_steps: int = param(
        0, 'Steps after which an episode is truncated (Gymnasium\'s TimeLimit); 0: the '
           'spec\'s limit (none when the spec has none).', low=0, high=10**9)
    vectorization: str = param(
        'auto', 'auto: the env\'s own vector entry point where it has one (CartPole), else '
                'Gymnasium\'s SyncVectorEnv stepped row by row; sync: always the latter; '
                'async: Gymnasium\'s AsyncVectorEnv (one process per env: for slow envs).',
        choices=VECTORIZATION)

    def validate(self) -> None:
        self.kwargs   # raises ConfigError naming env_kwargs

    @property
    def kwargs(self) -> dict:
        try:
            value = yaml.safe_load(self.env_kwargs) if self.env_kwargs.strip() else {}
        except yaml.YAMLError as exc:
            raise ConfigError('env_kwargs', f'not JSON or YAML: {exc}') from None
        if value is None:
            return {}
        if not isinstance(value, dict) or not all(isinstance(k, str) for k in value):
            raise ConfigError('env_kwargs', f'must be a mapping of names to values, got '
                                            f'{self.env_kwargs!r:.80}')
        return value


def resolve(env_id: str) -> str:
    """The registry id ``env_id`` names, after importing its ``module:`` (ConfigError naming
    env_id when the module does not import or the id is not registered)."""
    name = env_id
    if ':' in env_id:
        module, name = env_id.split(':', 1)
        try:
            importlib.import_module(module)
        except Exception as exc:   # a user's module: any error is a bad parameter
            raise ConfigError('env_id', f'cannot import module {module!r}: {exc}') from None
    if name not in gym.registry:
        close = sorted(k for k in gym.registry if k.split('-')[0].lower()
                       == name.split('-')[0].lower())
        hint = f' (registered: {", ".join(close)})' if close else ''
        raise ConfigError('env_id', f'{name!r} is not in Gymnasium\'s registry{hint}')
    return name


class GymRows:
    """N envs of one Gymnasium id stepped by rows with same-step autoreset: the vector env
    the env node serves on the generic path. ``observation_size`` columns per observation
    row, ``action_size`` per action row; ``continuous``: actions travel on
    ``continuous_action``."""

    metadata = {'autoreset_mode': AutoresetMode.SAME_STEP, 'render_modes': []}

    def __init__(self, env_id: str, num_envs: int, kwargs: dict | None = None,
                 max_episode_steps: int | None = None, vectorization: str = 'auto'):
        self.env_id = resolve(env_id)
        self.spec = gym.spec(self.env_id)
        self.kwargs = dict(kwargs or {})
        self.num_envs = n = int(num_envs)
        self.kwargs_make = dict(self.kwargs, **(
            {'max_episode_steps': int(max_episode_steps)} if max_episode_steps else {}))
        self.vector = self.workers = None
        if vectorization == 'async':
            # Spawned, not forked: the env node's process runs the middleware's threads.
            self.workers = make_vec(self.env_id, n, 'async', self.kwargs_make,
                                    shared_memory=False, context='spawn')
            self.envs = []
            obs_space = self.workers.single_observation_space
            act_space = self.workers.single_action_space
            self.max_episode_steps = int(max_episode_steps or 0) or \
                self.spec.max_episode_steps
            self.vectorization = 'async'
        elif vectorization == 'auto' and CartPoleRows.serves(self.spec):
            self.vector = CartPoleRows(self.spec, n, self.kwargs_make)
            vector_env = self.vector.env
            self.max_episode_steps = vector_env.max_episode_steps
            self.envs = []
            obs_space = vector_env.single_observation_space
            act_space = vector_env.single_action_space
            self.vectorization = 'vector_entry_point'
        else:
            sync = make_vec(self.env_id, n, 'sync', self.kwargs_make)
            self.envs = list(sync.envs)
            obs_space, act_space = sync.single_observation_space, sync.single_action_space
            self.max_episode_steps = self.envs[0].spec.max_episode_steps
            self.vectorization = 'sync'
        self.single_observation_space, self.single_action_space = obs_space, act_space
        try:
            self.observation_json = spaces.to_json(obs_space)
            self.action_json = spaces.to_json(act_space)
        except TypeError as exc:
            raise ConfigError('env_id', f'{self.env_id}: {exc}') from None
        self.observation_size = spaces.check(self.observation_json)
        self.action_size = spaces.check(self.action_json)
        self.continuous = not spaces.is_discrete(self.action_json)
        # A Discrete space (most toy envs) skips the general row conversions: one value.
        act, obs = self.action_json, self.observation_json
        self._discrete_action = (act['start'], act['start'] + act['n']) \
            if act['type'] == 'Discrete' else None
        self._discrete_observation = obs['type'] == 'Discrete'

    @property
    def unwrapped(self):
        """The first env without wrappers (its ``P`` is the model of a toy-text env); with
        async workers, one made here alike."""
        if self.workers is not None:
            return gym.make(self.env_id, **self.kwargs).unwrapped
        return self.envs[0].unwrapped if self.envs else self.vector.env

    def action_ok(self, action: np.ndarray) -> np.ndarray:
        """Per action row: inside the action space."""
        if self._discrete_action is not None and action.ndim == 1:
            low, high = self._discrete_action
            return (action >= low) & (action < high)
        return spaces.contains(self.action_json, np.asarray(action).reshape(len(action), -1))

    def _obs_row(self, obs):
        if self._discrete_observation:
            return float(obs)
        return spaces.flatten(self.observation_json, obs)

    def _action(self, row: np.ndarray):
        if self._discrete_action is not None:
            return int(row[0])
        return spaces.unflatten(self.action_json, row)

    def reset(self, *, seed=None, options=None):
        if self.vector is not None:
            return self.vector.reset(seed), {}
        if self.workers is not None:
            obs, _ = self.workers.reset(seed=seed)
            return spaces.flatten(self.observation_json, obs, self.num_envs), {}
        rows = np.empty((self.num_envs, self.observation_size))
        for i, env in enumerate(self.envs):
            obs, _ = env.reset(seed=None if seed is None else int(seed) + i)
            rows[i] = self._obs_row(obs)
        return rows, {}

    def step_rows(self, rows: np.ndarray, actions: np.ndarray):
        rows = np.asarray(rows, dtype=np.int64)
        actions = np.asarray(actions).reshape(rows.shape[0], -1)
        if self.vector is not None:
            return self.vector.step_rows(rows, actions)
        n = rows.shape[0]
        obs_rows = np.empty((n, self.observation_size))
        final_rows = np.empty((n, self.observation_size))
        reward = np.empty(n)
        terminated = np.zeros(n, dtype=bool)
        truncated = np.zeros(n, dtype=bool)
        if self.workers is not None:
            # AsyncVectorEnv's own workers, each told to step its env (SAME_STEP: it resets
            # an ended one itself), all at once, then each answer read.
            pipes = [self.workers.parent_pipes[i] for i in rows.tolist()]
            for pipe, action in zip(pipes, actions):
                pipe.send(('step', self._action(action)))
            for j, pipe in enumerate(pipes):
                (obs, r, term, trunc, info), ok = pipe.recv()
                if not ok:
                    self.workers._raise_if_errors([ok])
                obs_rows[j] = self._obs_row(obs)
                final_rows[j] = self._obs_row(info['final_obs']) if term or trunc \
                    else obs_rows[j]
                reward[j], terminated[j], truncated[j] = r, term, trunc
        else:
            for j, (i, action) in enumerate(zip(rows.tolist(), actions)):
                env = self.envs[i]
                obs, r, term, trunc, _ = env.step(self._action(action))
                final_rows[j] = self._obs_row(obs)
                reward[j], terminated[j], truncated[j] = r, term, trunc
                if term or trunc:   # SyncVectorEnv's SAME_STEP: reset within the step
                    obs, _ = env.reset()
                    obs_rows[j] = self._obs_row(obs)
                else:
                    obs_rows[j] = final_rows[j]
        ended = terminated | truncated
        return obs_rows, reward, terminated, truncated, {'final_obs': final_rows,
                                                         '_final_obs': ended}

    def close(self) -> None:
        for env in self.envs:
            env.close()
        if self.vector is not None:
            self.vector.env.close()
        if self.workers is not None:
            self.workers.close()


def make_vec(env_id: str, num_envs: int, mode: str, kwargs: dict, **vector_kwargs):
    """Gymnasium's Sync/AsyncVectorEnv of ``env_id`` in SAME_STEP autoreset mode (an unknown
    keyword argument of the env is a ConfigError naming env_kwargs)."""
    try:
        return gym.make_vec(env_id, num_envs=num_envs, vectorization_mode=mode,
                            vector_kwargs={'autoreset_mode': AutoresetMode.SAME_STEP,
                                           **vector_kwargs}, **kwargs)
    except TypeError as exc:
        raise ConfigError('env_kwargs', f'{env_id}: {exc}') from None


class CartPoleRows:
    """Gymnasium's ``CartPoleVectorEnv`` (CartPole's vector entry point) stepped by rows with
    same-step autoreset. Its own autoreset is next-step: an ended env is reset, from the one
    generator of the vector env, at the start of the next step. Here that reset is made at the
    end of the ending step, with the same draw its next step would make: with one env the
    episodes are exactly the vector env's; with several, the same dynamics and start
    distribution from the same seeded generator (which env gets which draw follows the
    same-step timing). A subset of rows is stepped by stepping all and putting the others back
    (CartPole's step draws nothing but those resets)."""

    IDS = ('CartPole-v0', 'CartPole-v1')

    @classmethod
    def serves(cls, spec) -> bool:
        return spec.id in cls.IDS and spec.vector_entry_point is not None

    def __init__(self, spec, num_envs: int, kwargs: dict):
        try:
            self.env = gym.make_vec(spec.id, num_envs=num_envs,
                                    vectorization_mode='vector_entry_point', **kwargs)
        except TypeError as exc:
            raise ConfigError('env_kwargs', f'{spec.id}: {exc}') from None
        self.num_envs = num_envs
        self._all = np.arange(num_envs)

    def reset(self, seed) -> np.ndarray:
        obs, _ = self.env.reset(seed=seed)
        return obs.astype(np.float64)

    def step_rows(self, rows: np.ndarray, actions: np.ndarray):
        env = self.env
        full = np.zeros(self.num_envs, dtype=np.int64)
        full[rows] = actions[:, 0]
        others = np.ones(self.num_envs, dtype=bool)
        others[rows] = False
        kept = (env.state[:, others].copy(), env.steps[others].copy()) if others.any() \
            else None
        obs, reward, terminated, truncated, _ = env.step(full)
        if kept is not None:
            env.state[:, others], env.steps[others] = kept
            obs[others] = env.state[:, others].T
        ended = (terminated | truncated) & ~others
        final = obs.astype(np.float64)
        first = final.copy()
        if ended.any():
            # What its next step would do first: draw the resets of the ended envs.
            env.state[:, ended] = env.np_random.uniform(low=env.low, high=env.high,
                                                        size=(4, int(ended.sum())))
            env.steps[ended] = 0
            first[ended] = env.state[:, ended].T.astype(np.float32)
        env.prev_done[:] = False
        return (first[rows], reward[rows].astype(np.float64), terminated[rows],
                truncated[rows], {'final_obs': final[rows], '_final_obs': ended[rows]})


def tabular_model(base) -> TabularModel | None:
    """The exact MDP of a toy-text env from its ``P`` (FrozenLake, CliffWalking, Taxi), or
    None when it has none. Its start distribution is the env's ``initial_state_distrib``:
    one state (``start``) for CliffWalking and FrozenLake, 300 for Taxi."""
    table = getattr(base, 'P', None)
    if not isinstance(table, dict) or not hasattr(base.observation_space, 'n') \
            or not hasattr(base.action_space, 'n'):
        return None
    n_s, n_a = int(base.observation_space.n), int(base.action_space.n)
    transition = np.zeros((n_s, n_a, n_s))
    reward = np.zeros((n_s, n_a, n_s))
    terminal = np.zeros(n_s, dtype=bool)
    for s in range(n_s):
        for a in range(n_a):
            for prob, nxt, r, done in table[s][a]:
                transition[s, a, nxt] += prob
                reward[s, a, nxt] = r
                if done:
                    terminal[nxt] = True
    initial = np.asarray(base.initial_state_distrib, dtype=np.float64)
    starts = np.flatnonzero(initial > 0)
    return TabularModel(transition, reward, terminal, int(starts[0]),
                        initial / initial.sum() if len(starts) > 1 else None)


def model(env) -> TabularModel | None:
    return tabular_model(env.unwrapped)


def _jsonable(value):
    try:
        json.dumps(value, allow_nan=False)
        return value
    except (TypeError, ValueError):
        return repr(value)


def describe(config: GymConfig, env: GymRows) -> dict:
    """The env part of the description: the spec, both spaces, the step limit."""
    spec = env.spec
    out = {
        'env_id': env.env_id,
        'observation_space': env.observation_json,
        'action_space': env.action_json,
        'observation_fields': spaces.field_names(env.observation_json),
        'action_fields': spaces.field_names(env.action_json, 'action'),
        'env_spec': {'id': spec.id, 'kwargs': {k: _jsonable(v) for k, v in env.kwargs.items()},
                     'max_episode_steps': env.max_episode_steps,
                     'reward_threshold': spec.reward_threshold,
                     'vectorization': env.vectorization},
        'parameters': dict(config.as_dict(), max_episode_steps=env.max_episode_steps),
    }
    if not env.max_episode_steps:   # no step limit: none is described
        del out['parameters']['max_episode_steps']
    grid = grid_map(env.unwrapped)
    if grid and env.observation_json['type'] == 'Discrete' and \
            env.observation_json['n'] % (len(grid) * len(grid[0])) == 0:
        out['map'] = grid   # the live view draws it (a state's cell: the contract's rule)
    names = ACTION_NAMES.get(type(env.unwrapped).__name__)
    if names and env.action_json == {'type': 'Discrete', 'n': len(names), 'start': 0}:
        out['action_names'] = list(names)
    return out


# The actions of the toy-text grid envs, in their order, as each env's documentation names
# them (the Q-table figure draws the moves as arrows).
ACTION_NAMES = {
    'FrozenLakeEnv': ('LEFT', 'DOWN', 'RIGHT', 'UP'),
    'CliffWalkingEnv': ('UP', 'RIGHT', 'DOWN', 'LEFT'),
    'TaxiEnv': ('SOUTH', 'NORTH', 'EAST', 'WEST', 'PICKUP', 'DROPOFF'),
}


def grid_map(base) -> list[str] | None:
    """The rows of S (start), F (free), H (a hole, or a cliff) and G (goal) of a toy-text grid
    env whose state's leading factor is its cell (state // states per cell, row by row):
    FrozenLake's ``desc``; CliffWalking's ``shape`` with its cliff, start and goal (the bottom
    row's ends); Taxi's walled ``desc`` (its cells are the letters between the walls, its four
    depots, where passengers wait and go, G). None for another env."""
    rows = getattr(base, 'desc', None)
    if rows is not None:
        grid = [b''.join(r).decode() if isinstance(r[0], bytes) else ''.join(map(str, r))
                for r in np.asarray(rows).tolist()]
        if set(''.join(grid)) <= set('SFHG'):
            return grid
        if grid[0].startswith('+') and grid[-1].startswith('+'):   # Taxi: walls around
            return [''.join('G' if c.isalpha() else 'F' for c in row[1:-1:2])
                    for row in grid[1:-1]]
        return None
    shape, cliff = getattr(base, 'shape', None), getattr(base, '_cliff', None)
    if shape is None or cliff is None or np.shape(cliff) != tuple(shape):
        return None
    cells = np.where(np.asarray(cliff, dtype=bool), 'H', 'F')
    cells.flat[int(base.start_state_index)] = 'S'
    cells[-1, -1] = 'G'
    return [''.join(r) for r in cells.tolist()]
