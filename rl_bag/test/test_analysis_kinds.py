"""The analysis tells the kind of run from the bag and sums each up as it should be read."""
import json
import math

import numpy as np
import pytest
from bag_fixtures import RunBag, bandit_run, frozen_lake_run, goal_run
from stream_fixtures import recorded_run

from rl_agent_node.bandits.bounds import lai_robbins
from rl_bag import bag_cli, reader
from rl_bag.plots import (learning_curve_figure, optimal_figure, pulls_figure, q_table_figure,
                          regret_figure, save, write_report)
from rl_bag.run_data import episode_table, load_run
from rl_bag.summary import bandit_episodes, sorted_regret, summary, summary_text
from rl_msgs_py import codec

PNG = b'\x89PNG\r\n\x1a\n'


def legends_clear_of_axes(fig) -> bool:
    """No legend of the figure overlaps any of its axes (where the data is), their tick
    labels, axis labels or titles."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    legends = [a.get_legend() for a in fig.axes if a.get_legend()] + list(fig.legends)
    assert legends, 'the figure has no legend'
    return not any(legend.get_window_extent(renderer).overlaps(
        ax.get_tightbbox(renderer, bbox_extra_artists=[])) for legend in legends
        for ax in fig.axes)


@pytest.mark.parametrize('algorithm,label', [('q_learning', 'FrozenLake-v1, Q-learning'),
                                             ('q_network', 'FrozenLake-v1, Q-network')])
def test_frozen_lake_headline_is_the_success_rate_over_all_evaluation_episodes(
        tmp_path, algorithm, label):
    rows = frozen_lake_run(tmp_path / 'run', algorithm=algorithm, train=100, evaluations=300)
    run = load_run(str(tmp_path / 'run'))
    evals = [r['return'] > 0 for r in rows if r['evaluation']]
    p = np.mean(evals)
    se = np.sqrt(p * (1 - p) / len(evals))
    text = summary_text(summary(run))
    assert f'Run kind:             {label}\n' in text
    assert (f'Success rate:         {p:.3f} ± {se:.3f} over all 300 evaluation episodes '
            f'({sum(evals)} reached the goal') in text
    # The agent's running rate (its own figure) stays, as a second line.
    train_last, eval_last = (r['success_rate'] for r in (
        [r for r in rows if not r['evaluation']][-1], rows[-1]))
    assert (f"Agent's running rate: train {train_last:.3f}, eval {eval_last:.3f} (its own "
            'figure at its last episode of each mode: the rate over its last 100 episodes '
            'since it last changed mode, of either mode)') in text
    paths, _ = write_report(run, str(tmp_path / 'out'))
    assert sorted(paths) == ['csv', 'learning_curve', 'q_table', 'summary']
    assert open(paths['q_table'], 'rb').read(8) == PNG


@pytest.mark.parametrize('recorded', [0, 2])
def test_the_headline_takes_the_first_evaluation_episodes_each_env_started(tmp_path, recorded):
    """3 envs; env 0 ends its evaluation episodes fast and fails them, env 1 ends 3. Without
    the launcher's sample (eval_per_env) in the bag: the first 3 of every env; with it: the
    first ``recorded`` of every env, whatever order they ended in."""
    bag = RunBag(tmp_path / 'envs')
    if recorded:
        bag.writer.add_metadata('rl_bag.run', {'recorder_parameters': json.dumps(
            {'eval_per_env': recorded})})
    bag.publish('description', codec.encode_description({
        'env_id': 'FrozenLake-v1', 'map': ['SF', 'FG'],
        'action_names': ['LEFT', 'DOWN', 'RIGHT', 'UP']}))
    ends = [(0, k, 0.0) for k in range(6)] + [(2, 0, 1.0), (1, 0, 1.0), (2, 1, 0.0),
                                              (1, 1, 0.0), (2, 2, 1.0), (1, 2, 1.0),
                                              (2, 3, 1.0)]
    bag.publish('episode_stats', codec.encode_episode_stats([dict(
        env_index=i, episode_id=0, length=5, evaluation=False, epsilon=0.5, success_rate=0.0,
        **{'return': 0.0}) for i in range(3)]))
    for env, episode, result in ends:
        bag.publish('episode_stats', codec.encode_episode_stats([dict(
            env_index=env, episode_id=episode + 1, length=3, evaluation=True, epsilon=0.0,
            success_rate=0.0, **{'return': result})]))
    bag.close()
    text = summary_text(summary(load_run(str(tmp_path / 'envs'))))
    per_env = recorded or 3
    wins = {2: 2, 3: 4}[per_env]          # env 1: 1, 0, 1; env 2: 1, 0, 1; env 0: none
    p = wins / (3 * per_env)
    launcher = " (the launcher's sample)" if recorded else ''
    assert (f'Success rate:         {p:.3f} ± {math.sqrt(p * (1 - p) / (3 * per_env)):.3f} '
            f'over {3 * per_env} evaluation episodes, the first {per_env} each of 3 envs '
            f'started{launcher} ({wins} reached the goal') in text


def test_a_planner_counts_every_episode(tmp_path):
    rows = frozen_lake_run(tmp_path / 'plan', algorithm='value_iteration', train=250,
                           evaluations=0)
    text = summary_text(summary(load_run(str(tmp_path / 'plan'))))
    wins = sum(r['return'] > 0 for r in rows)
    assert 'Run kind:             FrozenLake-v1, value iteration (planner)' in text
    assert f'over all 250 episodes (a planner acts greedily in every one) ({wins} reached' \
        in text


def test_bandit_summary_regret_beside_lai_robbins_pulls_and_optimal_share(tmp_path):
    theta = (0.2, 0.5, 0.8)
    truth = bandit_run(tmp_path / 'bandit', theta=theta, horizon=400)
    run = load_run(str(tmp_path / 'bandit'))
    stats = summary(run)
    b = stats['bandit']
    assert stats['kind'] == 'Bandit-v0, ucb1' and stats['kind_env'] == 'bandit'
    [episode] = b['episodes']
    assert episode.pulls == 400 and episode.regret == pytest.approx(truth['final_regret'][0])
    assert episode.bound == pytest.approx(lai_robbins(np.array(theta), 400))
    assert (b['pulls_per_arm'] == truth['pulls']).all()
    assert b['optimal_overall'] == pytest.approx(truth['optimal'].mean())
    text = summary_text(stats)
    assert f'Final regret:         {truth["final_regret"][0]:.2f} after 400 pulls' in text
    assert f'Lai-Robbins figure {episode.bound:.2f}' in text
    assert 'theta:                0.2 0.5 0.8 (from arm_values; best arm 2)' in text
    assert f'arm 2: {truth["pulls"][0, 2]} (best)' in text

    paths, _ = write_report(run, str(tmp_path / 'out'))
    # No 1x1 Q-table heat map, no one-point learning curve: the bandit's own figures instead.
    assert sorted(paths) == ['csv', 'optimal', 'pulls_csv', 'pulls_per_arm', 'regret',
                             'summary']
    for key in ('optimal', 'pulls_per_arm', 'regret'):
        assert open(paths[key], 'rb').read(8) == PNG
    lines = open(paths['pulls_csv']).read().splitlines()
    assert lines[0] == 'env_index,episode_id,step_id,expected_regret,cumulative_regret,optimal'
    assert len(lines) == 401


def test_a_bandit_episode_begun_at_the_stop_is_listed_apart_and_counted_nowhere(tmp_path):
    """Two finished episodes of 300 pulls, then 37 pulls of a third when the recording
    stopped: the pulls, regret, optimal share and pulls per arm are the two episodes'."""
    truth = bandit_run(tmp_path / 'stopped', horizon=300, episodes=2, begun=37)
    stats = summary(load_run(str(tmp_path / 'stopped')))
    b = stats['bandit']
    assert [(e.episode_id, e.pulls) for e in b['episodes']] == [(0, 300), (1, 300)]
    assert [(e.episode_id, e.pulls, e.finished) for e in b['apart']] == [(2, 37, False)]
    assert (b['pulls_per_arm'] == truth['pulls']).all() and b['pulls_per_arm'].sum() == 600
    assert b['optimal_overall'] == pytest.approx(truth['optimal'].mean())
    text = summary_text(stats)
    assert 'Pulls:                600 in 2 finished episode(s) of 1 env(s)\n' in text
    assert 'Not counted:          regret ' in text and \
        'after 37 pulls (env 0, episode 2, unfinished: horizon 300)' in text
    regrets = np.array(truth['final_regret'])
    assert (f'mean {regrets.mean():.2f} ± {regrets.std(ddof=1) / np.sqrt(2):.2f} over 2 finished '
            'episodes') in text
    assert 'of the pulls of the finished episodes' in text


def test_a_bandit_bag_without_arm_values_says_theta_is_unknown(tmp_path):
    bandit_run(tmp_path / 'old', horizon=100, episodes=3, arm_values=False)
    stats = summary(load_run(str(tmp_path / 'old')))
    assert all(e.theta is None and e.bound is None for e in stats['bandit']['episodes'])
    text = summary_text(stats)
    assert 'theta:                unknown: the bag has no arm_values topic' in text
    assert '; Lai-Robbins figure' not in text and 'over 3 finished episodes' in text
    assert write_report(load_run(str(tmp_path / 'old')), str(tmp_path / 'out'))[0]['regret']


def test_drifting_arms_take_theta_at_each_episode_start(tmp_path):
    truth = bandit_run(tmp_path / 'drift', horizon=300, episodes=2, drift=0.02)
    stats = summary(load_run(str(tmp_path / 'drift')))
    episodes = stats['bandit']['episodes']
    assert [e.theta.tolist() for e in episodes] == [t.tolist() for t in truth['theta0']]
    assert [e.regret for e in episodes] == pytest.approx(truth['final_regret'])
    assert 'the arms drift' in summary_text(stats)


def test_a_bandit_episode_still_running_is_analysed(tmp_path):
    truth = bandit_run(tmp_path / 'running', horizon=1000, stop_after=250)
    text = summary_text(summary(load_run(str(tmp_path / 'running'))))
    assert (f'Final regret:         {truth["final_regret"][0]:.2f} after 250 pulls (env 0, '
            'episode 0, unfinished: horizon 1000)') in text
    assert 'Episodes:             0 (0 train, 0 eval)' in text


def test_legends_never_cover_the_data(tmp_path):
    bandit_run(tmp_path / 'b', horizon=300, episodes=2)
    run = load_run(str(tmp_path / 'b'))
    rows, episodes = sorted_regret(run), bandit_episodes(run)
    stats = summary(run)
    frozen_lake_run(tmp_path / 'f')
    figures = [regret_figure(rows, episodes, stats['bandit']['setting'], 'regret'),
               optimal_figure(rows, episodes, 'optimal'),
               pulls_figure(stats['bandit']['pulls_per_arm'], episodes, 'pulls'),
               learning_curve_figure(episode_table(load_run(str(tmp_path / 'f'))), 'curve')]
    for i, fig in enumerate(figures):
        assert legends_clear_of_axes(fig), fig.axes[0].get_title()
        save(fig, str(tmp_path / f'{i}.png'))


def test_the_q_table_figure_greys_terminal_cells_and_scales_over_learned_values(tmp_path):
    """Holes and the goal keep the initial (optimistic) value: greyed and out of the colour
    scale; the axes are labelled; a long title stays clear of the colour bar."""
    rows = ['SFFF', 'FHFH', 'FFFH', 'HFFG']
    terminal = np.array([c in 'HG' for c in ''.join(rows)])
    q = np.ones((16, 4))
    q[~terminal] = np.random.default_rng(0).uniform(0.1, 0.6, ((~terminal).sum(), 4))
    fig = q_table_figure(q, {'map': rows, 'action_names': ['LEFT', 'DOWN', 'RIGHT', 'UP']},
                         'demo_2026_12_22-02_56_48_a_long_bag_name: Q-table and greedy policy')
    heatmap, colour_bar = fig.axes
    image = heatmap.images[0]
    cells = image.get_array()
    assert cells.mask.ravel().tolist() == terminal.tolist()
    assert image.get_clim() == pytest.approx((q[~terminal].max(axis=1).min(),
                                              q[~terminal].max(axis=1).max()))
    assert heatmap.get_xlabel() == 'map column' and heatmap.get_ylabel() == 'map row'
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    title, = [t for t in fig.texts + [ax.title for ax in fig.axes] if 'Q-table' in t.get_text()]
    extent = title.get_window_extent(renderer)
    assert not any(extent.overlaps(ax.get_tightbbox(renderer)) for ax in fig.axes)
    save(fig, str(tmp_path / 'q.png'))


def test_the_q_table_figure_greys_the_cells_never_learned_from(tmp_path):
    """CliffWalking, stopped early: the cells it never reached keep the initial 0, above
    every learned (negative) value; the agent's action_counts say which, and they are grey
    and out of the colour scale, as the cliff and the goal are."""
    rows = ['FFFF', 'FFFF', 'SHHG']
    q = np.zeros((12, 4))
    counts = np.zeros((12, 4), dtype=np.int64)
    learned = [8, 4, 5, 0]
    q[learned] = -np.arange(1, 17).reshape(4, 4)
    counts[learned] = 3
    bag = RunBag(tmp_path / 'cliff')
    bag.publish('description', codec.encode_description({
        'env_id': 'CliffWalking-v1', 'map': rows,
        'action_names': ['UP', 'RIGHT', 'DOWN', 'LEFT']}))
    bag.publish('episode_stats', codec.encode_episode_stats([dict(
        env_index=0, episode_id=0, length=9, evaluation=False, epsilon=0.5, success_rate=0.0,
        **{'return': -9.0})]))
    bag.publish('q_table', codec.encode_q_table(q))
    bag.publish('action_counts', codec.encode_action_counts(counts))
    bag.close()
    run = load_run(str(tmp_path / 'cliff'))
    assert (run.action_counts == counts).all()
    fig = q_table_figure(run.q_table, run.description, 'cliff: Q-table', run.action_counts)
    image = fig.axes[0].images[0]
    grey = image.get_array().mask.ravel()
    assert np.flatnonzero(~grey).tolist() == sorted(learned)
    assert image.get_clim() == pytest.approx((-13.0, -1.0))     # max_a over the learned rows
    paths, _ = write_report(run, str(tmp_path / 'out'))
    assert open(paths['q_table'], 'rb').read(8) == PNG
    # Without counts (a planner's table, an older bag) only the terminal cells are grey.
    plain = q_table_figure(q, run.description, 'cliff: Q-table').axes[0].images[0]
    assert np.flatnonzero(plain.get_array().mask.ravel()).tolist() == [9, 10, 11]


def test_analyze_and_learn_read_the_bag_once(tmp_path, monkeypatch):
    """One pass over the bag per command: the bandit summaries take the pulls per arm from the
    same pass as the analysis, ``learn`` its transitions from its own one pass."""
    passes = []
    messages = reader.Bag.messages

    def counted(bag, topics=None):
        passes.append(bag.path)
        return messages(bag, topics)
    monkeypatch.setattr(reader.Bag, 'messages', counted)
    bandit_run(tmp_path / 'bandit', horizon=100)
    assert bag_cli.main(['analyze', str(tmp_path / 'bandit'), '-o', str(tmp_path / 'out')]) == 0
    assert passes == [str(tmp_path / 'bandit')]
    recorded_run(tmp_path / 'lake', train=20, evaluations=5)
    passes.clear()
    assert bag_cli.main(['learn', str(tmp_path / 'lake'), '--out', str(tmp_path / 'q.npz')]) == 0
    assert passes == [str(tmp_path / 'lake')]


# (return, length, terminated, evaluation): every return below 0, as CliffWalking's always are
# and Taxi's are after a long drop-off, so `return > 0` would call every episode a failure.
GOAL_ENDS = [(-60.0, 60, False, False), (-13.0, 13, True, False), (-60.0, 60, False, True),
             (-15.0, 36, True, True), (-25.0, 25, True, True), (-200.0, 60, False, True)]


@pytest.mark.parametrize('env_id,reached', [('CliffWalking-v1', 'reached the goal'),
                                            ('Taxi-v4', 'dropped the passenger off')])
def test_the_success_rate_of_an_env_whose_only_termination_is_its_goal(tmp_path, env_id,
                                                                       reached):
    goal_run(tmp_path / 'run', env_id, GOAL_ENDS)
    run = load_run(str(tmp_path / 'run'))
    rows = episode_table(run)
    assert [r['success'] for r in rows] == [int(t) for _, _, t, _ in GOAL_ENDS]
    text = summary_text(summary(run))
    p, n = 2 / 4, 4
    assert (f'Success rate:         {p:.3f} ± {math.sqrt(p * (1 - p) / n):.3f} over all 4 '
            f'evaluation episodes (2 {reached}; ± one standard error)') in text
    assert 'Training success:     0.500 over all 2 training episodes' in text
    assert "Agent's running rate" not in text      # the agent's rule is return > 0
    paths, _ = write_report(run, str(tmp_path / 'out'))
    curve = learning_curve_figure(rows, 'curve')
    lines = {line.get_label(): line for ax in curve.axes for line in ax.get_lines()
             if line.get_label().startswith('success rate')}
    train, evaluation = (lines[f'success rate ({mode}), last 100 of its episodes']
                         for mode in ('train', 'eval'))
    # Each mode over its own episodes only (episodes 0-1 train, 2-5 eval), from where its
    # window holds half of them.
    assert train.get_xdata().tolist() == [1] and train.get_ydata().tolist() == [0.5]
    assert evaluation.get_xdata().tolist() == [4, 5]
    assert evaluation.get_ydata().tolist() == pytest.approx([2 / 3, 1 / 2])
    assert open(paths['learning_curve'], 'rb').read(8) == PNG


def test_without_the_final_reward_rows_the_goal_is_unknown_not_missed(tmp_path):
    goal_run(tmp_path / 'run', 'Taxi-v4', GOAL_ENDS, reward_rows=False)
    text = summary_text(summary(load_run(str(tmp_path / 'run'))))
    assert ('Success rate:         n/a: the bag has no final reward row of 4 of the 4 '
            'evaluation episodes sampled') in text
    assert 'Training success' not in text


@pytest.mark.parametrize('env_id,why', [
    ('CartPole-v1', 'CartPole has no goal: its episodes end by failing'),
    ('Pendulum-v1', 'Pendulum has no goal: it never terminates'),
    ('Blackjack-v1', 'Blackjack has no goal'),
    ('corridor_env:Corridor-v0', 'corridor_env:Corridor-v0 is not an env whose goal we know')])
def test_an_env_without_a_goal_says_so_from_its_definition(tmp_path, env_id, why):
    goal_run(tmp_path / 'run', env_id, GOAL_ENDS)
    run = load_run(str(tmp_path / 'run'))
    assert all(r['success'] is None for r in episode_table(run))
    stats = summary(run)
    assert f'Success rate:         n/a: {why}' in summary_text(stats)
    assert stats['goal'] is None        # and so the learning curve draws no success rate

