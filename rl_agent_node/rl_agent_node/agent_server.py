"""The agent side of the lock-step protocol, with no ROS: pairing, learning, answering.

:class:`AgentCore` is what every env stream of one agent shares: the algorithm, the mode
(train / eval), the episode statistics and when snapshots are due. :class:`StreamServer`
follows one env run (one env node): it keeps per env row the reward awaiting its state, the
step it last answered and the transition it last learned, so that

* a state past step 0 is handled once the reward with the same ids is in (either may arrive
  first; a state whose rewards are missing is held until they come);
* each transition is learned once, from the previous state and action of the same episode;
* a state answered before (the env republished it) gets the same action again, nothing learned;
* a non-terminal state is always answered, even after a terminal reward for the same ids
  (forged or stale): a forged ``terminated`` costs one fake transition, never the run.

Within one message: learn from its transitions, end its finished episodes (statistics, decay
per episode, the exact evaluation a stopping rule asks for, the switch to evaluation after
``train_episodes`` or when the rule stops training), then act on every row that needs an
answer, with one call into the algorithm (or into the policy the rule kept).

The agent node is a thin adapter around these classes; the in-process rollout loop drives the
same ones, so both run the same calls in the same order.
"""
from __future__ import annotations

import time
from collections import deque

import numpy as np

from rl_core.batches import ActionBatch, RewardBatch, StateBatch, Transitions
from rl_core.goals import SUCCESS_NONE, SUCCESS_RETURN, SUCCESS_TERMINATED

EVALUATION_MODES = ('train', 'eval')
# States held while their rewards are missing; beyond this the oldest is dropped (counted).
MAX_HELD = 64


class StepCounter:
    """What the agent did in each mode (``'train'``, ``'eval'``), counted as it acts: ``steps``,
    the action rows it chose (each steps one env once; answers sent again are not counted),
    and ``seconds``, the seconds it spent stepping: from starting on the first state message
    it answered in that mode to its latest action in it, summed over the stretches it spent
    in that mode (a change of mode ends a stretch). So ``steps / seconds`` is the mode's env
    steps per second of stepping, with every counted step inside the seconds."""

    def __init__(self, clock=time.monotonic):
        self.clock = clock
        self.steps = dict.fromkeys(EVALUATION_MODES, 0)
        self.seconds = dict.fromkeys(EVALUATION_MODES, 0.0)
        self._mode, self._last = None, 0.0

    def acted(self, mode: str, rows: int, began: float) -> None:
        """``rows`` actions chosen in ``mode`` for a message taken on at ``began``."""
        now = self.clock()
        self.seconds[mode] += now - (self._last if mode == self._mode else began)
        self.steps[mode] += rows
        self._mode, self._last = mode, now


class AgentCore:
    """The algorithm and what every stream shares. ``finish`` turns ended episodes into
    statistics rows (``contract.EPISODE_STATS_FIELDS`` order), decays the algorithm's schedules
    for training episodes and switches to evaluation after ``train_episodes`` of them.

    With a stopping ``rule`` (:class:`~rl_agent_node.convergence.ConvergenceRule`) and
    ``evaluate`` (a table -> the exact value of its first-index greedy policy), the greedy
    policy is evaluated whenever the rule says one is due; when the rule stops training the
    core switches to evaluation and acts with the best greedy policy the rule saw (``table``
    is then that policy's table) until the mode is set to train again. The decision depends
    only on the episodes, so a run stops at the same episode in one process and across nodes.
    ``stepping`` (:class:`StepCounter`) counts the actions chosen in each mode.

    With ``solved_return`` it switches to evaluation as well once the mean return of the last
    ``stats_window`` training episodes is at least that (Gymnasium's "solved") at the end of a
    batch; ``solved_at`` is then the training episodes done."""

    def __init__(self, algorithm, stats_window: int = 100, train_episodes: int = 0,
                 q_table_every: int = 0, mode: str = 'train', success_threshold: float = 0.0,
                 rule=None, evaluate=None, solved_return: float | None = None,
                 success_rule: str = SUCCESS_RETURN, clock=time.monotonic):
        if (rule is None) != (evaluate is None):
            raise ValueError('a stopping rule needs evaluate, and evaluate a rule')
        self.algorithm = algorithm
        self.rule, self.evaluate = rule, evaluate
        self.kept_policy: np.ndarray | None = None   # acting in eval once the rule stopped
        self.stats_window = int(stats_window)
        self.train_episodes = int(train_episodes)
        self.q_table_every = int(q_table_every)
        self.mode = mode
        self.success_threshold = success_threshold
        # rl_core.goals.success_rule: an env whose only termination is its goal (CliffWalking,
        # Taxi, ...): a terminated episode, whatever its return; an env without a goal
        # (CartPole, ...): no rate (NaN); else return > threshold.
        self.success_rule = success_rule
        self.successes = np.zeros(0, dtype=bool)   # the last stats_window outcomes
        self.solved_return = solved_return
        self.train_returns = np.zeros(0)   # the last stats_window training episodes' returns
        self.solved_at = 0
        self.train_episodes_done = 0
        self.episodes_done = 0
        self.snapshot_due = False      # a Q-table snapshot is due (q_table_every, mode change)
        self.switched_to_eval = False  # train_episodes reached in the last finish()
        self.stepping = StepCounter(clock)

    @property
    def evaluating(self) -> bool:
        return self.mode == 'eval'

    def set_mode(self, mode: str) -> None:
        if mode != self.mode:
            self.mode = mode
            self.successes = np.zeros(0, dtype=bool)
            self.snapshot_due = True
            if mode == 'train':
                self.kept_policy = None   # training again, from the learner's own table

    # --- acting: the learner, or the policy the stopping rule kept ---------------------------

    def act(self, rows: np.ndarray, states: np.ndarray, explore: bool) -> np.ndarray:
        if self.kept_policy is not None and self.evaluating:
            return self.kept_policy[states]
        return self.algorithm.act(rows, states, explore)

    def table(self) -> np.ndarray:
        """The values acted on: the kept policy's table once the rule stopped training."""
        if self.kept_policy is not None and self.evaluating:
            return self.rule.best_table
        return self.algorithm.table()

    def _observe(self) -> None:
        """The stopping rule's evaluation, when one is due; stops training if it says so."""
        rule = self.rule
        if rule is None or self.evaluating or rule.decision.stop:
            return
        done = self.train_episodes_done
        if not (rule.due(done) or (self.train_episodes and done >= self.train_episodes)):
            return
        table = np.array(self.algorithm.table(), dtype=np.float64)
        if rule.observe(done, self.evaluate(table), table).stop:
            self.kept_policy = rule.best_table.argmax(axis=1)
            self.set_mode('eval')
            self.switched_to_eval = True

    def finish(self, rows: np.ndarray, episode_ids: np.ndarray, returns: np.ndarray,
               lengths: np.ndarray, evaluation: np.ndarray,
               terminated: np.ndarray | None = None) -> np.ndarray:
        """Episodes that ended, in order (``terminated``: whether each terminated, else it
        was truncated); returns their statistics rows."""
        m = rows.shape[0]
        if self.success_rule == SUCCESS_NONE:
            rate = np.full(m, np.nan)
        else:
            if self.success_rule == SUCCESS_TERMINATED and terminated is not None:
                success = np.asarray(terminated, dtype=bool)
            else:
                success = returns > self.success_threshold
            history = np.concatenate((self.successes, success))
            cumulative = np.zeros(history.shape[0] + 1, dtype=np.int64)
            np.cumsum(history, out=cumulative[1:])
            end = np.arange(self.successes.shape[0] + 1, history.shape[0] + 1)
            begin = np.maximum(end - self.stats_window, 0)
            rate = (cumulative.take(end) - cumulative.take(begin)) / (end - begin)
            self.successes = history[-self.stats_window:]
        self.episodes_done += m
        n_train = m - int(np.count_nonzero(evaluation))
        before = self.train_episodes_done
        if n_train:
            self.algorithm.end_episodes(rows if n_train == m else rows[~evaluation])
            self.train_episodes_done += n_train
            if self.solved_return is not None:
                self.train_returns = np.concatenate((
                    self.train_returns, returns if n_train == m else returns[~evaluation]
                ))[-self.stats_window:]
            every = self.q_table_every
            if every and before // every != self.train_episodes_done // every:
                self.snapshot_due = True
        epsilon = self.algorithm.epsilon
        stats = np.empty((m, 7))
        stats[:, 0], stats[:, 1], stats[:, 2], stats[:, 3] = rows, episode_ids, returns, lengths
        stats[:, 4], stats[:, 5] = rate, evaluation
        # epsilon where the episode trained (evaluation rows act greedily: 0)
        np.multiply(~evaluation, 0.0 if epsilon is None else float(epsilon), out=stats[:, 6])
        self.switched_to_eval = False
        if n_train:
            self._observe()
        if self.evaluating:
            return stats
        solved = bool(n_train) and not self.solved_at and self.solved_return is not None \
            and self.train_returns.shape[0] == self.stats_window \
            and float(self.train_returns.mean()) >= self.solved_return
        if solved:   # once: training again afterwards is the user's word
            self.solved_at = self.train_episodes_done
        if solved or \
                self.train_episodes and before < self.train_episodes <= self.train_episodes_done:
            self.set_mode('eval')
            self.switched_to_eval = True
        return stats


class StreamServer:
    """Follows one env run's stream of ``num_rows`` envs; its rows are the agent's rows
    ``row_offset .. row_offset + num_rows - 1``. A row's observation is a state index below
    ``n_states`` (if given), or with ``observation_size`` a vector of that many values; its
    action one integer, or with ``action_size`` a vector of that many floats (a Box)."""

    def __init__(self, core: AgentCore, num_rows: int, row_offset: int = 0, run_id: int = 0,
                 agent_id: int = 0, n_states: int | None = None,
                 observation_size: int | None = None, action_size: int | None = None):
        self.core = core
        self.row_offset = int(row_offset)
        self.agent_id = int(agent_id)
        self.n_states = n_states
        self.observation_size, self.action_size = observation_size, action_size
        self.counters = {'transitions': 0, 'episodes': 0, 'actions': 0, 'resent': 0,
                         'unpaired_steps': 0, 'held': 0, 'rejected_malformed': 0,
                         'rejected_out_of_range': 0, 'rejected_stale': 0,
                         'rejected_foreign': 0}
        self.bind(run_id, num_rows)

    def bind(self, run_id: int, num_rows: int) -> None:
        """Follows run ``run_id`` from now on: everything known of another run is forgotten
        (a restarted env numbers its episodes from 0 again)."""
        self.run_id = int(run_id)
        self.num_rows = r = int(num_rows)

        def ids():
            return np.full(r, -1, dtype=np.int64)
        self.reward_episode, self.reward_step = ids(), ids()
        self.reward_value = np.zeros(r)
        self.reward_terminated = np.zeros(r, dtype=bool)
        self.reward_truncated = np.zeros(r, dtype=bool)
        self.acted_episode, self.acted_step = ids(), ids()
        self.acted_state = np.zeros(r, dtype=np.int64) if self.observation_size is None \
            else np.zeros((r, self.observation_size))
        self.acted_action = ids() if self.action_size is None \
            else np.zeros((r, self.action_size))
        self.learned_episode, self.learned_step = ids(), ids()
        self.episode_seen = ids()
        self.episode_id = ids()                     # the episode whose statistics accumulate
        self.episode_eval = np.zeros(r, dtype=bool)
        self.episode_return = np.zeros(r)
        self.episode_length = np.zeros(r, dtype=np.int64)
        self.held: deque[StateBatch] = deque()

    # --- inputs ---------------------------------------------------------------------------

    def _accept(self, batch) -> np.ndarray | None:
        """The rows of ``batch`` to use (a mask), or None for a foreign or unusable one."""
        if batch.run_id != self.run_id:
            self.counters['rejected_foreign'] += 1
            return None
        ok = batch.env_index < self.num_rows
        if not ok.all():
            self.counters['rejected_out_of_range'] += int((~ok).sum())
        return ok

    def on_reward(self, batch: RewardBatch) -> list[tuple[ActionBatch, np.ndarray | None]]:
        """Keeps the rewards; answers the held states they complete."""
        ok = self._accept(batch)
        if ok is None:
            return []
        ok &= batch.step_id > 0
        columns = (batch.env_index, batch.episode_id, batch.step_id, batch.reward,
                   batch.terminated, batch.truncated)
        if not ok.all():
            self.counters['rejected_out_of_range'] += int((batch.step_id == 0).sum())
            columns = tuple(column[ok] for column in columns)
        i, episode, step, value, terminated, truncated = columns
        self.reward_episode[i], self.reward_step[i] = episode, step
        self.reward_value[i] = value
        self.reward_terminated[i], self.reward_truncated[i] = terminated, truncated
        return self._release_held()

    def on_state(self, batch: StateBatch) -> list[tuple[ActionBatch, np.ndarray | None]]:
        """Answers the state rows it can (or holds them until their rewards are in).
        Returns [(actions, finished episodes' statistics rows or None)]."""
        ok = self._accept(batch)
        if ok is None:
            return []
        states = batch.observation[:, 0]
        if self.n_states is not None:
            valid = (states >= 0) & (states < self.n_states) & (states == np.trunc(states))
            if not valid.all():
                self.counters['rejected_out_of_range'] += int((ok & ~valid).sum())
                ok &= valid
        if not ok.all():
            batch = batch.select(ok)
        if len(batch) == 0:
            return []
        later = batch.step_id > 0
        if len(batch) > 1 and np.bincount(batch.env_index + self.num_rows * ~later,
                                          minlength=2 * self.num_rows).max() > 1:
            self.counters['rejected_malformed'] += 1   # one env twice in one role
            return []
        if not self._paired(batch, later):
            self.held.append(batch)
            self.counters['held'] += 1
            if len(self.held) > MAX_HELD:
                self.held.popleft()
                self.counters['unpaired_steps'] += 1
            return []
        result = self._process(batch, later)
        return [] if result is None else [result]

    def _release_held(self):
        """Answers the held states whose rewards are all in now, oldest first."""
        out = []
        while self.held and self._paired(self.held[0]):
            batch = self.held.popleft()
            out.append(self._process(batch))
        return [o for o in out if o is not None]

    def _paired(self, batch: StateBatch, later: np.ndarray | None = None) -> bool:
        """Whether the reward of every row past step 0 is in."""
        i, k = batch.env_index, batch.step_id
        if later is None:
            later = k > 0
        return bool((((self.reward_episode[i] == batch.episode_id) & (self.reward_step[i] == k))
                     | ~later).all())

    # --- learning and acting ------------------------------------------------------------------

    def _process(self, batch: StateBatch, later: np.ndarray | None = None):
        core, c = self.core, self.counters
        began = core.stepping.clock()
        i, e, k = batch.env_index, batch.episode_id, batch.step_id
        s = batch.observation[:, 0].astype(np.int64) if self.observation_size is None \
            else batch.observation
        n = i.shape[0]
        offset = self.row_offset
        stale = e < self.episode_seen[i]
        later = k > 0 if later is None else later
        n_stale = int(np.count_nonzero(stale))
        if n_stale:
            c['rejected_stale'] += n_stale
            first = ~later & ~stale
            later = later & ~stale
        else:
            first = ~later
        n_later = int(np.count_nonzero(later))
        n_first = int(np.count_nonzero(first))
        # A part that is the whole message (no episode ended) is used as it is: a masked copy
        # costs as much as the arithmetic on it.
        act = np.zeros(n, dtype=bool)
        resend = np.zeros(n, dtype=bool)
        finished = None
        if n_later:
            whole = n_later == n
            ia, ea, ka, sa = (i, e, k, s) if whole else (i[later], e[later], k[later], s[later])
            # Not stale, so the episode seen is this row's (each env once per part).
            self.episode_seen[ia] = ea
            same_episode = self.acted_episode[ia] == ea
            acted_step = self.acted_step[ia]
            previous = same_episode & (acted_step == ka - 1)
            answered = same_episode & (acted_step == ka)
            already = (self.learned_episode[ia] == ea) & (self.learned_step[ia] == ka)
            learn = previous & ~already
            reward = self.reward_value[ia]
            terminated = self.reward_terminated[ia]
            truncated = self.reward_truncated[ia]
            tracked = self.episode_id[ia] == ea
            n_learn = int(np.count_nonzero(learn))
            if n_learn:
                if n_learn == ia.shape[0]:
                    rl, el, kl, rw, sl, tl, ul, tr = ia, ea, ka, reward, sa, terminated, \
                        truncated, tracked
                else:
                    rl, el, kl, rw, sl, tl, ul, tr = ia[learn], ea[learn], ka[learn], \
                        reward[learn], sa[learn], terminated[learn], truncated[learn], \
                        tracked[learn]
                if not core.evaluating:
                    core.algorithm.learn(Transitions(
                        rl + offset, self.acted_state[rl], self.acted_action[rl], rw, sl, tl,
                        ul))
                self.learned_episode[rl], self.learned_step[rl] = el, kl
                c['transitions'] += n_learn
                if not tr.all():
                    rl, rw = rl[tr], rw[tr]
                self.episode_return[rl] += rw
                self.episode_length[rl] += 1
            c['unpaired_steps'] += ia.shape[0] - int(np.count_nonzero(previous | already
                                                                      | answered))
            done = terminated | truncated
            ended = learn & done & tracked
            if ended.any():
                re = ia[ended]
                finished = (re, ea[ended], self.episode_return[re], self.episode_length[re],
                            self.episode_eval[re], terminated[ended])
                self.episode_id[re] = -1
            go_on = ~done
            if whole:
                act, resend = go_on & ~answered, go_on & answered
            else:
                act[later], resend[later] = go_on & ~answered, go_on & answered
        stats = None
        if finished is not None:
            # Episodes end before anything else is decided: the next episodes start in the
            # mode that follows (train_episodes reached), and act with the decayed epsilon.
            c['episodes'] += int(finished[0].shape[0])
            stats = core.finish(finished[0] + offset, *finished[1:])
        if n_first:
            ib, eb = i[first], e[first]
            self.episode_seen[ib] = np.maximum(self.episode_seen[ib], eb)
            answered = (self.acted_episode[ib] == eb) & (self.acted_step[ib] == 0)
            new = ~answered
            if new.any():
                rn = ib[new]
                self.episode_id[rn] = eb[new]
                self.episode_eval[rn] = core.evaluating
                self.episode_return[rn] = 0.0
                self.episode_length[rn] = 0
            act[first], resend[first] = new, answered
        n_act = int(np.count_nonzero(act))
        n_resend = int(np.count_nonzero(resend))
        if not (n_act or n_resend):
            return None if stats is None else (None, stats)
        if n_act:
            ir, er, kr, sr = i[act], e[act], k[act], s[act]
            chosen = core.act(ir + offset, sr, not core.evaluating)
            self.acted_episode[ir], self.acted_step[ir] = er, kr
            self.acted_state[ir], self.acted_action[ir] = sr, chosen
            c['actions'] += n_act
            core.stepping.acted(core.mode, n_act, began)
            if not n_resend:
                return ActionBatch(ir, er, kr, chosen, self.run_id, batch.batch,
                                   self.agent_id), stats
        c['resent'] += n_resend
        out = act | resend
        actions = np.zeros((n,) + self.acted_action.shape[1:], self.acted_action.dtype)
        if n_act:
            actions[act] = chosen
        actions[resend] = self.acted_action[i[resend]]
        answer = ActionBatch(i[out], e[out], k[out], actions[out], self.run_id, batch.batch,
                             self.agent_id)
        return answer, stats
