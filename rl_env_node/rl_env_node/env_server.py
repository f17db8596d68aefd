"""The env side of the lock-step protocol over one vector env, with no ROS.

Which step each env awaits, which action rows are valid, stepping the valid ones together,
and the rows to publish: one reward batch and one state batch per step of the batch (the final
state of an ended episode and the next episode's first state travel in the same state batch:
same-step autoreset). The env node is a thin adapter around this class (decode, call, encode,
publish); the in-process rollout loop drives the very same class, which is what makes a run
through the nodes and a run in one process the same run.

State rows come in a fixed order: first the rows of the envs that stepped (step k+1 > 0, in the
order of the reward rows, which have the same ids), then the first states of the episodes that
started (step 0).

Lanes pipeline the two sides. With ``lanes`` L > 1 the N envs are split into L contiguous lanes
(env i is in lane i * L // N) and each lane is its own batch: its own state and reward
messages, answered and stepped on its own. While the agent answers one lane the env steps
another, so on two cores both nodes compute at once instead of taking turns (EnvPool's
``batch_size`` < ``num_envs`` is the same idea). Every method that publishes returns one
output per lane it touches, lowest lane first; an action message that mixes lanes is stepped
lane by lane, so the lanes stay apart whatever the agent sends.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from rl_core.batches import ActionBatch, RewardBatch, StateBatch

REJECTION_REASONS = ('malformed', 'out_of_range', 'stale', 'duplicate', 'foreign')
# Two lanes from this many envs on (lanes=0, the default): on two cores the overlap pays once
# a lane has about a thousand rows; below that the cost of a message more each way outweighs it
# (bench/lockstep.py measures both).
TWO_LANES_FROM = 2048


def default_lanes(num_envs: int) -> int:
    return 2 if num_envs >= TWO_LANES_FROM else 1


@dataclass(frozen=True)
class StepOutput:
    """What the env publishes after a step (or a start, reset or republish)."""
    state: StateBatch
    reward: RewardBatch | None = None   # None when every state row is a step 0
    info: np.ndarray | None = None      # (n, ids + info fields) rows of the step-info topic
    started: np.ndarray | None = None   # env rows whose episode started in this output


@dataclass(frozen=True)
class RepublishPolicy:
    """When an env whose state went out unanswered publishes it again: after
    max(period, rtt_factor x the measured round trip), doubling with every further attempt
    for the same step, capped at max_period. So a lost message costs one period, a slow agent
    is never answered faster than it answers, and a vanished agent costs a trickle."""
    period: float = 0.5
    max_period: float = 8.0
    rtt_factor: float = 4.0

    def due(self, published_at: np.ndarray, attempts: np.ndarray, rtt: float,
            now: float) -> np.ndarray:
        wait = np.minimum(self.max_period, max(self.period, self.rtt_factor * rtt)
                          * np.exp2(np.minimum(attempts, 16)))
        return now - published_at >= wait


class EnvServer:
    """``server = EnvServer(vector_env, seed, run_id)``; ``server.start()`` gives the first
    states, ``server.on_action(actions)`` steps and gives the next ones (a list of outputs,
    one per lane)."""

    def __init__(self, env, seed: int, run_id: int, info_fields: tuple[str, ...] | None = None,
                 republish: RepublishPolicy = RepublishPolicy(), exclusive_agent: bool = False,
                 agent_timeout: float = 5.0, clock=time.monotonic, lanes: int = 1):
        self.env = env
        self.seed = int(seed)
        self.run_id = int(run_id)
        self.num_envs = n = int(env.num_envs)
        # Which action rows are in the action space: the env's own check where it has one
        # (any space: rl_msgs_py.spaces.contains on the rows), else a Discrete's range.
        self.n_actions = getattr(env.single_action_space, 'n', None)
        self.action_ok = getattr(env, 'action_ok', None) or (
            lambda action: (action >= 0) & (action < self.n_actions))
        # Columns of an observation row (1: a Discrete observation, as in contract v2).
        self.observation_size = k = int(getattr(env, 'observation_size', 1))
        if not 1 <= lanes <= n:
            raise ValueError(f'lanes must be in [1, num_envs={n}], got {lanes}')
        self.lanes = int(lanes)
        self.lane_of = np.arange(n) * self.lanes // n
        self.info_keys = tuple(info_fields[3:]) if info_fields else ()
        self.republish = republish
        self.exclusive_agent = exclusive_agent
        self.agent_timeout = agent_timeout
        self.clock = clock
        self.started = False
        self.batch = 0
        self.episode_id = np.full(n, -1, dtype=np.int64)
        self.step_id = np.zeros(n, dtype=np.int64)
        self.observation = np.zeros((n, k), dtype=np.float64)
        # The reward that led to each env's current step (republished with its state).
        self.reward = np.zeros(n)
        self.terminated = np.zeros(n, dtype=bool)
        self.truncated = np.zeros(n, dtype=bool)
        # The ids of the last action applied to each env: a second copy is a duplicate.
        self.applied_episode = np.full(n, -1, dtype=np.int64)
        self.applied_step = np.full(n, -1, dtype=np.int64)
        # Envs whose episode ended at their last step and whose next episode's step 0 is not
        # answered yet: a republished step-0 state comes with that final row and its reward
        # again, or a lost final reward would lose the episode's last transition for good.
        self.final_pending = np.zeros(n, dtype=bool)
        self.final_observation = np.zeros((n, k), dtype=np.float64)
        # Where each env's awaited row (and an ended episode's final row) sits in the message
        # that last carried it, by its batch number: a republish keeps that order.
        self.sent_in = np.zeros(n, dtype=np.int64)
        self.slot = np.zeros(n, dtype=np.int64)
        self.final_slot = np.zeros(n, dtype=np.int64)
        self.awaiting = np.zeros(n, dtype=bool)
        self.published_at = np.zeros(n)
        self.attempts = np.zeros(n, dtype=np.int64)
        self.rtt = 0.0                      # smoothed publish -> valid action, seconds
        # An agent is its writer's participant with the id its actions carry (the id alone
        # where the writer is not known): a rogue copying the id is another agent.
        self.bound_agent = None             # with exclusive_agent: the agent served
        self.bound_agent_seen = 0.0
        self.agents_recent: set = set()     # agents with valid actions since last asked
        self.counters = {'accepted': 0, 'steps': 0, 'episodes': 0, 'republished': 0,
                         'action_messages': 0, 'stepped_batches': 0,
                         **{f'rejected_{r}': 0 for r in REJECTION_REASONS}}
        self._all = np.arange(n)
        self._zeros = np.zeros(n, dtype=np.int64)
        # The vector env's one-env step, when it has one and nothing else is needed per step.
        self._step_one = getattr(getattr(env, 'unwrapped', env), 'step_one', None) \
            if not self.info_keys else None

    # --- start and reset ----------------------------------------------------------------

    def start(self) -> list[StepOutput]:
        """The first reset (env i seeded with seed + i): every env's step-0 state."""
        obs, _ = self.env.reset(seed=self.seed)
        self.started = True
        return self._begin(self._all, obs)

    def reset(self) -> list[StepOutput]:
        """Abandons the episodes in flight (no final row: no action was taken since their last
        reward) and starts new ones on every env; before the start it is the start."""
        if not self.started:
            return self.start()
        obs, _ = self.env.reset()
        return self._begin(self._all, obs)

    def _begin(self, rows: np.ndarray, obs: np.ndarray) -> list[StepOutput]:
        self.episode_id[rows] += 1
        self.step_id[rows] = 0
        self.final_pending[rows] = False
        self.observation[rows] = np.asarray(obs, dtype=np.float64).reshape(len(rows), -1)
        return [self._publish_states(rows[m], started=rows[m]) for m in self._lanes_of(rows)]

    def _lanes_of(self, rows: np.ndarray) -> list:
        """Selectors of ``rows`` by lane, lowest lane first, each keeping the rows' order: one
        that takes them all when they are in one lane (the usual case)."""
        if self.lanes == 1:
            return [slice(None)]
        lane = self.lane_of[rows]
        if lane.shape[0] == 0 or lane.min() == lane.max():
            return [slice(None)]
        return [lane == j for j in np.unique(lane)]

    # --- the lock-step ------------------------------------------------------------------

    def on_action(self, batch: ActionBatch, sender: bytes | None = None) -> list[StepOutput]:
        """Steps every env whose row is valid (ids of the step it awaits, an action in range);
        counts the others by reason. Empty when nothing stepped. ``sender``: the participant
        that wrote the message (writer_ids.participant), None where it is not known."""
        c = self.counters
        if batch.run_id != self.run_id:
            c['rejected_foreign'] += 1
            return []
        now = self.clock()
        agent = (sender, batch.agent_id)
        if self.exclusive_agent and not self._agent_allowed(agent, now):
            c['rejected_foreign'] += 1
            return []
        c['action_messages'] += 1
        n = len(batch)
        if not self.started:
            c['rejected_stale'] += n
            return []
        if n == 1 and self._step_one is not None:
            out = self._on_one_action(batch, agent, now)
            return [] if out is None else [out]
        rows, episode, step, action = batch.env_index, batch.episode_id, batch.step_id, \
            batch.action
        in_range = rows < self.num_envs
        if not in_range.all():
            c['rejected_out_of_range'] += int(n - in_range.sum())
            rows, episode, step, action = rows[in_range], episode[in_range], step[in_range], \
                action[in_range]
        current = (episode == self.episode_id[rows]) & (step == self.step_id[rows]) \
            & self.awaiting[rows]
        valid_action = self.action_ok(action)
        valid = current & valid_action
        if not valid.all():
            duplicate = ~current & (episode == self.applied_episode[rows]) \
                & (step == self.applied_step[rows])
            c['rejected_duplicate'] += int(duplicate.sum())
            c['rejected_stale'] += int((~current & ~duplicate).sum())
            c['rejected_out_of_range'] += int((current & ~valid_action).sum())
            rows, action = rows[valid], action[valid]
        if rows.shape[0] > 1 and np.bincount(rows, minlength=self.num_envs).max() > 1:
            first = np.unique(rows, return_index=True)[1]   # an env answered twice: the
            c['rejected_duplicate'] += int(rows.shape[0] - first.shape[0])   # first one wins
            first.sort()
            rows, action = rows[first], action[first]
        if rows.shape[0] == 0:
            return []
        if self.exclusive_agent:
            self.bound_agent, self.bound_agent_seen = agent, now
        self.agents_recent.add(agent)
        self.rtt = 0.9 * self.rtt + 0.1 * float(now - self.published_at[rows].min()) \
            if self.rtt else float(now - self.published_at[rows].min())
        return [self._step(rows[m], action[m]) for m in self._lanes_of(rows)]

    def _on_one_action(self, batch: ActionBatch, agent, now: float) -> StepOutput | None:
        """:meth:`on_action` for a one-row message, in plain Python: one env stepped one step
        at a time is a robot-in-the-loop user's speed, and numpy's per-call cost would be
        most of it. The same checks, counters and outputs as the batch path."""
        c = self.counters
        i, episode, step, action = int(batch.env_index[0]), int(batch.episode_id[0]), \
            int(batch.step_id[0]), int(batch.action[0])
        if i >= self.num_envs:
            c['rejected_out_of_range'] += 1
            return None
        if episode != self.episode_id[i] or step != self.step_id[i] or not self.awaiting[i]:
            duplicate = episode == self.applied_episode[i] and step == self.applied_step[i]
            c['rejected_duplicate' if duplicate else 'rejected_stale'] += 1
            return None
        if not 0 <= action < self.n_actions:
            c['rejected_out_of_range'] += 1
            return None
        if self.exclusive_agent:
            self.bound_agent, self.bound_agent_seen = agent, now
        self.agents_recent.add(agent)
        trip = now - float(self.published_at[i])
        self.rtt = 0.9 * self.rtt + 0.1 * trip if self.rtt else trip
        obs, reward, terminated, truncated, final, ended = self._step_one(i, action)
        c['accepted'] += 1
        c['steps'] += 1
        c['stepped_batches'] += 1
        self.applied_episode[i] = episode
        self.applied_step[i] = step
        self.step_id[i] = step + 1
        self.reward[i], self.terminated[i], self.truncated[i] = reward, terminated, truncated
        self.batch += 1
        rows = np.array([i])
        reward_batch = RewardBatch(rows, np.array([episode]), np.array([step + 1]),
                                   np.array([float(reward)]), np.array([terminated]),
                                   np.array([truncated]), self.run_id, self.batch)
        self.final_pending[i] = ended
        if ended:
            c['episodes'] += 1
            self.episode_id[i] = episode + 1
            self.step_id[i] = 0
            self.observation[i] = obs
            self.final_observation[i] = final
            state = StateBatch(np.array([i, i]), np.array([episode, episode + 1]),
                               np.array([step + 1, 0]), np.array([[float(final)], [float(obs)]]),
                               self.run_id, self.batch)
            started = rows
        else:
            self.observation[i] = final
            state = StateBatch(rows, reward_batch.episode_id, reward_batch.step_id,
                               np.array([[float(final)]]), self.run_id, self.batch)
            started = None
        self.sent_in[i], self.slot[i], self.final_slot[i] = self.batch, int(ended), 0
        self.awaiting[i] = True
        self.published_at[i] = self.clock()
        self.attempts[i] = 0
        return StepOutput(state, reward_batch, None, started)

    def _agent_allowed(self, agent, now: float) -> bool:
        if self.bound_agent is None or agent == self.bound_agent:
            return True
        if now - self.bound_agent_seen > self.agent_timeout:
            self.bound_agent = None     # the agent served went silent: serve the next one
            return True
        return False

    def _step(self, rows: np.ndarray, action: np.ndarray) -> StepOutput:
        c = self.counters
        obs, reward, terminated, truncated, info = self.env.step_rows(rows, action)
        n = rows.shape[0]
        obs = np.asarray(obs, dtype=np.float64).reshape(n, -1)
        c['accepted'] += n
        c['steps'] += n
        c['stepped_batches'] += 1
        episode = self.episode_id[rows]
        step = self.step_id[rows]
        self.applied_episode[rows], self.applied_step[rows] = episode, step
        step = step + 1
        self.step_id[rows] = step
        ended = info['_final_obs']
        final = np.where(ended[:, None], np.asarray(info['final_obs'], dtype=np.float64)
                         .reshape(n, -1), obs)
        self.observation[rows] = final
        self.reward[rows], self.terminated[rows], self.truncated[rows] = reward, terminated, \
            truncated
        self.batch += 1
        reward_batch = RewardBatch(rows, episode, step, np.asarray(reward, dtype=np.float64),
                                   terminated, truncated, self.run_id, self.batch)
        info_rows = None
        if self.info_keys:
            info_rows = np.column_stack([rows, episode, step]
                                        + [np.asarray(info[k], dtype=np.float64)
                                           for k in self.info_keys])
        n_ended = int(np.count_nonzero(ended))
        self.final_pending[rows] = ended
        if n_ended:
            # Same-step autoreset: the final rows, then the next episodes' first rows.
            restarted = rows[ended]
            self.final_observation[restarted] = final[ended]
            self.counters['episodes'] += n_ended
            next_episode = episode[ended] + 1
            self.episode_id[restarted] = next_episode
            self.step_id[restarted] = 0
            first = obs[ended]
            self.observation[restarted] = first
            state_rows = np.concatenate((rows, restarted))
            observations = np.concatenate((final, first))
            state_episode = np.concatenate((episode, next_episode))
            state_step = np.concatenate((step, self._zeros[:n_ended]))
        else:
            restarted = None
            state_rows, observations, state_episode, state_step = rows, final, episode, step
        self._placed(rows, rows[:0] if restarted is None else restarted)
        self.awaiting[rows] = True
        self.published_at[rows] = self.clock()
        self.attempts[rows] = 0
        state = StateBatch(state_rows, state_episode, state_step, observations, self.run_id,
                           self.batch)
        return StepOutput(state, reward_batch, info_rows, restarted)

    def _publish_states(self, rows: np.ndarray, started: np.ndarray | None = None,
                        republish: bool = False) -> StepOutput:
        """The awaited states of ``rows`` (and the rewards that led to those past step 0):
        rows past step 0 first, then the step-0 ones. Republished, a step-0 row whose previous
        episode ended at the env's last step brings that episode's final row and reward along,
        as the message of that step had them, and every row keeps its place in the message it
        repeats: the agent acts on a message's rows in their order (one exploration draw each),
        so a repeat in another order would make a lost message change a seeded run."""
        stepped = rows[self.step_id[rows] > 0]
        fresh = rows[self.step_id[rows] == 0]
        ended = fresh[self.final_pending[fresh]] if republish and fresh.size else fresh[:0]
        self.batch += 1
        awaited = np.concatenate([stepped, fresh])
        self.awaiting[awaited] = True
        self.published_at[awaited] = self.clock()
        if republish:
            self.attempts[awaited] += 1
        else:
            self.attempts[awaited] = 0
        past = np.concatenate([stepped, ended])
        past_episode = np.concatenate([self.episode_id[stepped], self.applied_episode[ended]])
        past_step = np.concatenate([self.step_id[stepped], self.applied_step[ended] + 1])
        past_observation = np.concatenate([self.observation[stepped],
                                           self.final_observation[ended]])
        if republish:
            place = np.lexsort((np.concatenate([self.slot[stepped], self.final_slot[ended]]),
                                self.sent_in[past]))
            past, past_episode, past_step, past_observation = past[place], \
                past_episode[place], past_step[place], past_observation[place]
            fresh = fresh[np.lexsort((self.slot[fresh], self.sent_in[fresh]))]
        else:
            self._placed(past, fresh)
        reward = None
        if past.size:
            reward = RewardBatch(past, past_episode, past_step, self.reward[past],
                                 self.terminated[past], self.truncated[past], self.run_id,
                                 self.batch)
        state = StateBatch(np.concatenate([past, fresh]),
                           np.concatenate([past_episode, self.episode_id[fresh]]),
                           np.concatenate([past_step, self.step_id[fresh]]),
                           np.concatenate([past_observation, self.observation[fresh]]),
                           self.run_id, self.batch)
        return StepOutput(state, reward, None, started)

    def _placed(self, rows: np.ndarray, started: np.ndarray) -> None:
        """Notes where message ``self.batch`` has each env's row: ``rows`` (past step 0; an
        ended episode's final row), then ``started`` (step 0), for a republish to keep."""
        n = rows.shape[0]
        self.sent_in[rows] = self.sent_in[started] = self.batch
        self.slot[rows] = np.arange(n)
        ended = self.final_pending[rows] & (self.step_id[rows] == 0)
        self.final_slot[rows[ended]] = np.flatnonzero(ended)
        self.slot[started] = n + np.arange(started.shape[0])

    # --- recovery -----------------------------------------------------------------------

    def stalled(self) -> list[StepOutput]:
        """The awaited states whose answer is overdue (see :class:`RepublishPolicy`), again."""
        if not self.started:
            return []
        due = self.awaiting & self.republish.due(self.published_at, self.attempts, self.rtt,
                                                 self.clock())
        if not due.any():
            return []
        rows = np.flatnonzero(due)
        self.counters['republished'] += int(rows.shape[0])
        return [self._publish_states(rows[m], republish=True) for m in self._lanes_of(rows)]

    def take_agents_recent(self) -> set:
        """Agents (participant, id) that had actions accepted since the last call (then
        forgotten)."""
        agents, self.agents_recent = self.agents_recent, set()
        return agents
