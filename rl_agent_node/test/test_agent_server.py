"""The agent side of the lock-step protocol, without ROS: pairing by ids in any order, one
answer per step, each transition learned once, and no way to wedge it."""
import numpy as np

from rl_agent_node.agent_server import AgentCore, StreamServer
from rl_agent_node.q_learning import QLearning, QLearningConfig
from rl_core.batches import make_reward_batch, make_state_batch
from rl_core.goals import SUCCESS_NONE, SUCCESS_TERMINATED

RUN = 5


class Recorder(QLearning):
    """Q-learning that remembers what it was asked to learn."""

    def __init__(self):
        super().__init__(QLearningConfig(epsilon=0.0, learning_rate=0.5), 16, 4, seed=0)
        self.learned = []

    def learn(self, batch):
        self.learned += list(zip(batch.rows.tolist(), batch.states.tolist(),
                                 batch.actions.tolist(), batch.rewards.tolist(),
                                 batch.next_states.tolist(), batch.terminated.tolist()))
        return super().learn(batch)


def stream(n=2, **core):
    return StreamServer(AgentCore(Recorder(), **core), n, 0, RUN, agent_id=9, n_states=16)


def state(rows, episode, step, obs, run=RUN):
    return make_state_batch(rows, episode, step, np.asarray(obs, float)[:, None], run)


def reward(rows, episode, step, r, term=False, trunc=False, run=RUN):
    return make_reward_batch(rows, episode, step, r, term, trunc, run)


def answers(results):
    return [a for a, _ in results if a is not None]


def test_step_zero_is_answered_at_once_with_the_states_ids():
    s = stream()
    (a,) = answers(s.on_state(state([0, 1], 0, 0, [0, 0])))
    assert a.env_index.tolist() == [0, 1] and a.step_id.tolist() == [0, 0]
    assert (a.run_id, a.agent_id) == (RUN, 9)


def test_a_state_that_overtakes_its_reward_waits_for_it():
    s = stream(n=1)
    s.on_state(state([0], 0, 0, [0]))
    assert s.on_state(state([0], 0, 1, [4])) == []          # the reward is not in yet
    assert s.counters['held'] == 1
    (a,) = answers(s.on_reward(reward([0], 0, 1, 0.0)))
    assert a.step_id.tolist() == [1]
    assert len(s.core.algorithm.learned) == 1


def test_a_repeated_state_gets_the_same_action_and_is_not_learned_twice():
    s = stream(n=1)
    first = answers(s.on_state(state([0], 0, 0, [0])))[0].action[0]
    again = answers(s.on_state(state([0], 0, 0, [0])))[0].action[0]
    assert first == again and s.counters['resent'] == 1
    s.on_reward(reward([0], 0, 1, 0.0))
    answers(s.on_state(state([0], 0, 1, [4])))
    s.on_reward(reward([0], 0, 1, 0.0))
    answers(s.on_state(state([0], 0, 1, [4])))
    assert len(s.core.algorithm.learned) == 1 and s.counters['resent'] == 2


def test_final_row_and_next_first_row_in_one_message():
    s = stream(n=2)
    s.on_state(state([0, 1], 0, 0, [14, 0]))
    s.on_reward(reward([0, 1], 0, 1, [1.0, 0.0], [True, False]))
    results = s.on_state(state([0, 1, 0], [0, 0, 1], [1, 1, 0], [15, 4, 0]))
    (a,) = answers(results)
    # env 0's final state is learned, not answered; its next episode's first state is.
    assert list(zip(a.env_index.tolist(), a.episode_id.tolist(), a.step_id.tolist())) == \
        [(1, 0, 1), (0, 1, 0)]
    stats = [st for _, st in results if st is not None][0]
    assert stats[:, :4].tolist() == [[0, 0, 1.0, 1]]
    assert [t[0] for t in s.core.algorithm.learned] == [0, 1]
    assert s.core.algorithm.learned[0][5] is True


def test_a_forged_terminal_costs_one_transition_never_the_run():
    s = stream(n=1)
    s.on_state(state([0], 0, 0, [0]))
    # A rogue (that knows the run id) answers first with "reward 1, terminated" ...
    s.on_reward(reward([0], 0, 1, 1.0, True))
    assert answers(s.on_state(state([0], 0, 1, [4]))) == []
    # ... then the env's real step arrives: it is answered.
    s.on_reward(reward([0], 0, 1, 0.0))
    (a,) = answers(s.on_state(state([0], 0, 1, [4])))
    assert a.step_id.tolist() == [1]
    # And training goes on from there.
    s.on_reward(reward([0], 0, 2, 0.0))
    assert answers(s.on_state(state([0], 0, 2, [8])))


def test_another_runs_messages_are_foreign_and_change_nothing():
    s = stream(n=1)
    assert s.on_state(state([0], 0, 0, [0], run=RUN + 1)) == []
    assert s.on_reward(reward([0], 0, 1, 1.0, True, run=RUN + 1)) == []
    assert s.counters['rejected_foreign'] == 2 and not s.core.algorithm.learned


def test_rows_beyond_the_env_and_states_beyond_the_space_are_out_of_range():
    s = stream(n=1)
    assert s.on_state(state([3], 0, 0, [0])) == []
    assert s.on_state(state([0], 0, 0, [99])) == []
    assert s.counters['rejected_out_of_range'] == 2


def test_episodes_of_an_older_id_are_stale():
    s = stream(n=1)
    s.on_state(state([0], 3, 0, [0]))
    assert s.on_state(state([0], 2, 0, [0])) == []
    assert s.counters['rejected_stale'] == 1


def test_train_episodes_switches_to_evaluation_and_stats_say_so():
    s = stream(n=1, train_episodes=1)
    learned = s.core.algorithm.learned
    s.on_state(state([0], 0, 0, [14]))
    s.on_reward(reward([0], 0, 1, 1.0, True))
    s.on_state(state([0, 0], [0, 1], [1, 0], [15, 0]))
    assert s.core.evaluating and s.core.switched_to_eval and len(learned) == 1
    # The episode that begins with the end of the last training one is already evaluated.
    s.on_reward(reward([0], 1, 1, 0.0, True))
    (stats,) = [st for _, st in s.on_state(state([0, 0], [1, 2], [1, 0], [5, 0]))
                if st is not None]
    assert stats[0, 5] == 1.0 and stats[0, 6] == 0.0    # evaluation, epsilon 0
    assert len(learned) == 1                             # and nothing more was learned


def test_solved_switches_to_evaluation_once_the_window_mean_reaches_the_target():
    """Checked at the end of each batch of finished episodes (the last 3 here): a window
    reaching the target in the middle of a batch and falling below by its end is not solved."""
    core = AgentCore(Recorder(), stats_window=3, solved_return=10.0)

    def end(*returns):
        n = len(returns)
        core.finish(np.arange(n), np.zeros(n, dtype=np.int64), np.array(returns, float),
                    np.ones(n, dtype=np.int64), np.zeros(n, dtype=bool))
    end(10.0, 10.0)                      # two episodes: the window is not full
    end(10.0, 0.0)                       # [10, 10, 10] in between, [10, 10, 0] at the end
    assert not core.evaluating and core.solved_at == 0
    end(20.0)                            # [10, 0, 20]: 10
    assert core.evaluating and core.switched_to_eval and core.solved_at == 5
    core.set_mode('train')               # training again is the user's word: no new switch
    end(30.0)
    assert not core.evaluating and core.solved_at == 5


def test_where_the_goal_is_the_only_termination_a_terminated_episode_is_a_success():
    """CliffWalking's and Taxi's returns say nothing of the goal (a drop-off after a long
    search is below 0); their only termination is the goal, a truncation is the step limit."""
    def running_rates(**core):
        s = stream(n=1, **core)
        s.on_state(state([0], 0, 0, [14]))
        s.on_reward(reward([0], 0, 1, -5.0, term=True))          # reached, return < 0
        rates = [st[0, 4] for _, st in s.on_state(state([0, 0], [0, 1], [1, 0], [15, 0]))
                 if st is not None]
        s.on_reward(reward([0], 1, 1, 3.0, trunc=True))          # the step limit, return > 0
        rates += [st[0, 4] for _, st in s.on_state(state([0, 0], [1, 2], [1, 0], [5, 0]))
                  if st is not None]
        return rates
    assert running_rates(success_rule=SUCCESS_TERMINATED) == [1.0, 0.5]
    assert running_rates() == [0.0, 0.5]                         # return > 0 (FrozenLake)
    assert np.isnan(running_rates(success_rule=SUCCESS_NONE)).all()   # CartPole: no goal


class Ticks:
    """A clock that moves one second each time it is read."""

    def __init__(self):
        self.now = 0.0

    def __call__(self):
        self.now += 1.0
        return self.now


def test_the_steps_of_each_mode_are_the_actions_chosen_in_it_over_its_stretches():
    s = StreamServer(AgentCore(Recorder(), train_episodes=1, clock=Ticks()), 2, 0, RUN,
                     n_states=16)
    stepping = s.core.stepping
    s.on_state(state([0, 1], 0, 0, [14, 0]))             # read at 1, answered at 2
    assert (stepping.steps, stepping.seconds) == ({'train': 2, 'eval': 0},
                                                  {'train': 1.0, 'eval': 0.0})
    s.on_state(state([0, 1], 0, 0, [14, 0]))             # answered again: not counted
    s.on_reward(reward([0, 1], 0, 1, [1.0, 0.0], [True, False]))
    # The episode of env 0 ends: the switch comes first, so all three rows act in eval
    # (env 1's episode under way too: its steps go by the mode when chosen).
    s.on_state(state([0, 1, 0], [0, 0, 1], [1, 1, 0], [15, 4, 0]))
    assert s.core.evaluating
    assert stepping.steps == {'train': 2, 'eval': 2} and stepping.seconds['eval'] == 1.0
    s.core.set_mode('train')                             # the user's word: training again
    s.on_reward(reward([0, 1], [1, 0], [1, 2], 0.0))
    s.on_state(state([0, 1], [1, 0], [1, 2], [4, 8]))
    # A new stretch of training: its own seconds, not the time spent evaluating.
    assert stepping.steps == {'train': 4, 'eval': 2}
    assert stepping.seconds == {'train': 2.0, 'eval': 1.0}
    s.on_reward(reward([0, 1], [1, 0], [2, 3], 0.0))
    s.on_state(state([0, 1], [1, 0], [2, 3], [8, 9]))    # the stretch goes on
    assert stepping.steps['train'] == 6 and stepping.seconds['train'] == 4.0
    assert sum(stepping.steps.values()) == s.counters['actions']
