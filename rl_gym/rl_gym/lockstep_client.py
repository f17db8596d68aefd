"""The client side of the lock-step protocol for a Gymnasium caller, with no ROS.

An agent node answers whatever state comes; a Gymnasium caller instead asks for one step of
every env at a time (``step(actions)``) and waits for its outcome. :class:`LockstepClient`
follows one env run of ``num_envs`` envs (rl_msgs_py/README.md, "The lock-step protocol") and
keeps, per env, the ids of the state the caller answers next and what has come back for the
step in flight:

* a step of env i is complete once its reward and its next state are in (paired by ids: DDS
  may deliver them in either order), and, when the episode ended, the next episode's step-0
  row (same-step autoreset: it travels in the same state message as the final row);
* a state that comes again for the step answered means the env did not get (or lost) the
  answer: the same action is sent again, nothing else (the contract's resend rule);
* rows of other steps (an old republish, another episode) are counted as stale and ignored;
* step-0 rows of a newer episode than the one in flight, with its step incomplete, mean the
  episodes were reset by someone else (the env's ``reset`` service): :attr:`reset_elsewhere`.

The ROS adapter (``rl_gym.ros_link``) decodes messages and hands the batches in; a test drives
this class against the env node's own server (``rl_env_node.env_server``) without ROS.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rl_core.batches import ActionBatch, RewardBatch, StateBatch


@dataclass(frozen=True)
class StepResult:
    """One step of every env, Gymnasium's way (same-step autoreset): ``observation`` is the
    next episode's first one where the episode ended, ``final_observation`` the last one
    there (rows of ``ended``)."""
    observation: np.ndarray          # (n, observation_size) rows
    reward: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    final_observation: np.ndarray    # (n, observation_size); meaningful where ended
    ended: np.ndarray
    # The episodes that ended (rows of ``ended``, in env order): ids, returns, lengths.
    ended_episode: np.ndarray
    ended_return: np.ndarray
    ended_length: np.ndarray


class LockstepClient:
    """``client.start_reset()`` then feed batches until ``client.reset_ready()``,
    ``client.take_reset()``; each step: ``client.answer(actions)`` (an ActionBatch to
    publish), feed until ``client.step_ready()``, ``client.take_step()``."""

    def __init__(self, run_id: int, num_envs: int, observation_size: int, agent_id: int):
        self.run_id, self.num_envs, self.agent_id = int(run_id), int(num_envs), int(agent_id)
        n, size = self.num_envs, int(observation_size)
        self.observation_size = size
        self.episode = np.full(n, -1, dtype=np.int64)   # the state answered next: its ids
        self.step = np.zeros(n, dtype=np.int64)
        self.observation = np.zeros((n, size))
        self.in_flight = False
        self.action = None                               # the answer in flight, per env
        self.batch = 0                                   # the newest state batch seen
        # What came back for the step in flight.
        self.has_reward = np.zeros(n, dtype=bool)
        self.reward = np.zeros(n)
        self.terminated = np.zeros(n, dtype=bool)
        self.truncated = np.zeros(n, dtype=bool)
        self.has_next = np.zeros(n, dtype=bool)
        self.next_observation = np.zeros((n, size))
        # Step-0 rows of episodes newer than the one in flight (after an episode end, a
        # reset, or a run's start): the newest per env.
        self.first_episode = np.full(n, -1, dtype=np.int64)
        self.first_observation = np.zeros((n, size))
        # The episodes under way: return and length so far.
        self.episode_return = np.zeros(n)
        self.episode_length = np.zeros(n, dtype=np.int64)
        self.resetting = False
        # Someone else reset the episodes while a step was in flight (a newer episode's first
        # state without the final row of the step in flight).
        self.reset_elsewhere = False
        self.resend: list[int] = []                      # envs whose answer is due again
        self.counters = {'rejected_stale': 0, 'rejected_foreign': 0,
                         'rejected_out_of_range': 0, 'resent': 0, 'steps': 0}

    # --- inputs ---------------------------------------------------------------------------

    def _rows(self, batch) -> np.ndarray | None:
        if batch.run_id != self.run_id:
            self.counters['rejected_foreign'] += 1
            return None
        ok = batch.env_index < self.num_envs
        if not ok.all():
            self.counters['rejected_out_of_range'] += int((~ok).sum())
        return ok

    def on_reward(self, batch: RewardBatch) -> None:
        ok = self._rows(batch)
        if ok is None:
            return
        i, e, k = batch.env_index, batch.episode_id, batch.step_id
        j = np.minimum(i, self.num_envs - 1)                 # rows out of range are not ok
        mask = ok & self.in_flight & (e == self.episode[j]) & (k == self.step[j] + 1)
        self.counters['rejected_stale'] += int(np.count_nonzero(ok & ~mask))
        if mask.any():
            i = i[mask]
            self.has_reward[i] = True
            self.reward[i] = batch.reward[mask]
            self.terminated[i] = batch.terminated[mask]
            self.truncated[i] = batch.truncated[mask]

    def on_state(self, batch: StateBatch) -> None:
        ok = self._rows(batch)
        if ok is None:
            return
        self.batch = max(self.batch, int(batch.batch))
        i, e, k = batch.env_index, batch.episode_id, batch.step_id
        j = np.minimum(i, self.num_envs - 1)
        episode, step = self.episode[j], self.step[j]
        # A newer episode's first state: the next one after an episode end, or the start of
        # every episode after a reset (ours or someone else's); the newest per env is kept.
        first = ok & (k == 0) & (e > episode)
        current = ok & ~first & (e == episode)
        following = current & self.in_flight & (k == step + 1)
        # The state answered, again: our answer did not reach the env (resend it); or, with
        # nothing in flight, the state the caller answers next, again (nothing to do).
        repeated = current & (k == step)
        self.counters['rejected_stale'] += int(np.count_nonzero(
            ok & ~first & ~following & ~repeated))
        if following.any():
            rows = i[following]
            self.has_next[rows] = True
            self.next_observation[rows] = batch.observation[following]
        if self.in_flight and repeated.any():
            self.resend.extend(i[repeated].tolist())
        if first.any():
            newer = first.copy()
            newer[first] = e[first] > self.first_episode[i[first]]
            rows = i[newer]
            self.first_episode[rows] = e[newer]
            self.first_observation[rows] = batch.observation[newer]
            # An episode's end comes with its final row in the same message; a newer
            # episode's start without one is a reset: the env's reset service was called.
            if self.in_flight and not self.has_next[i[first]].all():
                self.reset_elsewhere = True

    # --- reset ----------------------------------------------------------------------------

    def start_reset(self) -> None:
        """The caller asks for new episodes on every env (the adapter calls the env's reset
        service, or the run is starting): the newest step-0 rows from now on are taken."""
        self.in_flight = False
        self.resetting = True
        self.reset_elsewhere = False

    def fresh_episodes(self) -> bool:
        """Whether every env's newest episode has begun and not been answered yet (after an
        episode end on a one-env run, or a run that started by itself): a reset can take
        these without asking the env for new ones."""
        return bool((self.first_episode > self.episode).all())

    def at_episode_start(self) -> bool:
        """Whether every env's state to answer next is the first of an episode nobody has
        answered yet (after an episode's end): a one-env caller's reset takes it as it is."""
        return not self.in_flight and not self.resetting and bool(
            ((self.step == 0) & (self.episode >= 0)).all())

    def reset_ready(self) -> bool:
        return self.resetting and self.fresh_episodes()

    def take_reset(self) -> np.ndarray:
        """Every env's first observation (rows); the caller answers these next."""
        begun = self.first_episode > self.episode       # abandoned: no statistics for them
        self.episode_return[begun], self.episode_length[begun] = 0.0, 0
        self.episode[:] = self.first_episode
        self.step[:] = 0
        self.observation[:] = self.first_observation
        self.resetting = False
        return self.observation.copy()

    # --- steps ----------------------------------------------------------------------------

    def answer(self, actions: np.ndarray) -> ActionBatch:
        """The action message answering every env's current state: ``actions`` one row per
        env, (n,) or (n, k), int64 (``action``) or float64 (``continuous_action``)."""
        if self.resetting or (self.episode < 0).any():
            raise RuntimeError('step before reset')
        self.action = actions
        self.in_flight = True
        self.has_reward[:] = False
        self.has_next[:] = False
        self.resend.clear()
        return self._actions(np.arange(self.num_envs))

    def _actions(self, rows: np.ndarray) -> ActionBatch:
        return ActionBatch(rows, self.episode[rows], self.step[rows], self.action[rows],
                           self.run_id, self.batch, self.agent_id)

    def take_resend(self) -> ActionBatch | None:
        """The answers to send again (their state came again), once each."""
        if not self.resend:
            return None
        rows = np.unique(np.asarray(self.resend, dtype=np.int64))
        self.resend.clear()
        self.counters['resent'] += int(rows.shape[0])
        return self._actions(rows)

    def step_ready(self) -> bool:
        ended = self.terminated | self.truncated
        return self.in_flight and bool((self.has_reward & self.has_next & (
            ~ended | (self.first_episode > self.episode))).all())

    def waiting_for(self) -> str:
        """What the step in flight still waits for, in words (for a timeout's message)."""
        missing_reward = np.flatnonzero(~self.has_reward)
        missing_state = np.flatnonzero(~self.has_next)
        parts = []
        if missing_reward.size:
            parts.append(f'the rewards of {missing_reward.size} env(s) (first env '
                         f'{missing_reward[0]}, episode {self.episode[missing_reward[0]]}, '
                         f'step {self.step[missing_reward[0]] + 1})')
        if missing_state.size:
            parts.append(f'the states of {missing_state.size} env(s)')
        return ' and '.join(parts) or "the next episodes' first states"

    def take_step(self) -> StepResult:
        ended = self.terminated | self.truncated
        final = self.next_observation.copy()
        observation = np.where(ended[:, None], self.first_observation, final)
        self.episode_return += self.reward
        self.episode_length += 1
        result = StepResult(observation, self.reward.copy(), self.terminated.copy(),
                            self.truncated.copy(), final, ended, self.episode[ended],
                            self.episode_return[ended], self.episode_length[ended])
        self.episode_return[ended], self.episode_length[ended] = 0.0, 0
        self.episode[ended] = self.first_episode[ended]
        self.step[ended] = 0
        self.step[~ended] += 1
        self.observation[:] = observation
        self.in_flight = False
        self.counters['steps'] += self.num_envs
        return result
