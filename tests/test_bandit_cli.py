"""The bandit demo and the experiments CLI, end to end: strategy specs and sweeps, the CSVs,
the figure (bounds within the axes, fixed colours), progress bars, outputs kept on a crash."""
from __future__ import annotations

import csv
import fcntl
import os
import pty
import struct
import subprocess
import sys
import termios

import numpy as np
import pytest

from rl_core.config import ConfigError
from rl_env_node.envs.bandit import BanditConfig
from rl_experiments import bandit_experiments
from rl_experiments.bandit_outputs import bounds
from rl_experiments.bandit_plot import COLOURS, colours_for, regret_figure
from rl_experiments.bandit_runs import PRESETS, STATED_INSTANCE, run_bandits
from rl_experiments.bandit_specs import SpecError, parse_spec, parse_sweep

# The tests share module-scoped runs: on parallel workers they stay on one (make test).
pytestmark = pytest.mark.xdist_group(__name__)


def run(args, env=None, timeout=600):
    return subprocess.run([sys.executable, '-m'] + args, env=env, capture_output=True,
                          text=True, timeout=timeout)


def test_experiments_write_csv_and_plot_with_both_bounds(tmp_path):
    out = tmp_path / 'out'
    proc = run(['rl_experiments.bandit_experiments', '--runs', '30', '--horizon', '400',
                '--strategies', 'greedy,ucb1,thompson', '--points', '50', '--out', str(out)])
    assert proc.returncode == 0, proc.stderr
    with open(out / 'summary.csv') as f:
        summary = {row['strategy']: row for row in csv.DictReader(f)}
    assert set(summary) == {'greedy', 'ucb1', 'thompson'}
    assert all(int(r['runs']) == 30 and int(r['horizon']) == 400 for r in summary.values())
    assert float(summary['ucb1']['mean_regret']) < float(summary['ucb1']['ucb1_bound'])
    with open(out / 'regret.csv') as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 3 * 50 and rows[-1]['t'] == '400'
    assert all(float(r['ci95_low']) <= float(r['mean_cumulative_regret'])
               <= float(r['ci95_high']) for r in rows)
    assert (out / 'regret.png').stat().st_size > 10_000
    assert '| thompson |' in proc.stdout


def test_experiments_refuse_bad_parameters(tmp_path):
    proc = run(['rl_experiments.bandit_experiments', '--probs', '0.5,1.2', '--out',
                str(tmp_path)])
    assert proc.returncode == 2 and "'probs'" in proc.stderr
    proc = run(['rl_experiments.bandit_experiments', '--strategies', 'ucb2', '--out',
                str(tmp_path)])
    assert proc.returncode == 2 and 'ucb2' in proc.stderr


# --- strategy specs and sweeps -----------------------------------------------------------------

def test_strategy_specs_name_presets_strategies_and_their_parameters():
    spec = parse_spec('ucb1:c=1.5')
    assert (spec.label, spec.family, spec.algorithm) == ('ucb1:exploration=1.5', 'ucb1', 'ucb1')
    assert spec.parameters == {'exploration': 1.5}
    spec = parse_spec('epsilon_decay:epsilon_decay_c=3')
    assert spec.algorithm == 'epsilon_greedy' and spec.parameters == {
        'epsilon': 1.0, 'epsilon_schedule': 'decay', 'epsilon_decay_c': 3.0}
    assert parse_spec('optimistic_greedy').parameters == {}
    assert parse_spec('epsilon_decay').changed == ()
    spec = parse_spec('thompson:prior=normal,reward_std=2')
    assert spec.parameters == {'prior': 'normal', 'reward_std': 2.0}
    sweep = parse_sweep('epsilon_greedy:epsilon=0.01,0.05,0.1')
    assert [s.label for s in sweep] == ['epsilon_greedy:epsilon=0.01',
                                        'epsilon_greedy:epsilon=0.05',
                                        'epsilon_greedy:epsilon=0.1']
    assert [s.parameters['epsilon'] for s in sweep] == [0.01, 0.05, 0.1]


@pytest.mark.parametrize('text,sweep,name', [
    ('ucb1:exploration=-1', False, 'exploration'),
    ('ucb1:c=abc', False, 'exploration'),
    ('epsilon_greedy:bogus=1', False, 'bogus'),
    ('epsilon_greedy:epsilon_schedule=sometimes', False, 'epsilon_schedule'),
    ('thompson:prior=cauchy', False, 'prior'),
    ('epsilon_greedy:epsilon=0.1,2', True, 'epsilon'),
    ('constant_step:step_size=0.1,zero', True, 'step_size'),
])
def test_bad_strategy_parameters_are_refused_naming_them(text, sweep, name):
    with pytest.raises(ConfigError) as err:
        parse_sweep(text) if sweep else parse_spec(text)
    assert err.value.name == name


@pytest.mark.parametrize('text,sweep', [
    ('ucb2', False), ('ucb1:exploration', False), (':c=1', False),
    ('ucb1', True), ('epsilon_greedy:epsilon=0.1,0.1', True)])
def test_malformed_strategy_specs_are_refused(text, sweep):
    with pytest.raises(SpecError):
        parse_sweep(text) if sweep else parse_spec(text)


@pytest.mark.parametrize('args,needle', [
    (['--strategy', 'ucb1:exploration=-1'], "invalid parameter 'exploration'"),
    (['--sweep', 'epsilon_greedy:epsilon=0.1,x'], "invalid parameter 'epsilon'"),
    (['--strategy', 'ucb1', '--strategies', 'ucb1'], 'given twice: ucb1'),
    (['--distribution', 'gaussian', '--strategy', 'thompson:prior=beta'],
     'thompson:prior=beta: thompson with prior beta needs rewards in [0, 1]'),
])
def test_the_cli_refuses_bad_strategies_before_running_any(tmp_path, args, needle):
    out = tmp_path / 'out'
    proc = run(['rl_experiments.bandit_experiments', '--runs', '2', '--horizon', '20',
                '--out', str(out)] + args)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert needle in proc.stderr and 'Traceback' not in proc.stderr
    assert not out.exists(), 'nothing was run, nothing written'


def test_gaussian_experiments_run_every_strategy_and_write_the_per_seed_csv(tmp_path):
    out = tmp_path / 'out'
    proc = run(['rl_experiments.bandit_experiments', '--distribution', 'gaussian', '--probs',
                '0.1,0.5,-0.2', '--runs', '7', '--horizon', '150', '--strategy',
                'thompson:prior=normal', '--sweep', 'ucb1:c=0.5,1', '--strategies',
                ','.join(PRESETS), '--out', str(out)])
    assert proc.returncode == 0, proc.stdout + proc.stderr
    labels = list(PRESETS) + ['thompson:prior=normal', 'ucb1:exploration=0.5',
                              'ucb1:exploration=1.0']
    with open(out / 'summary.csv') as f:
        summary = {row['strategy']: row for row in csv.DictReader(f)}
    assert list(summary) == labels
    with open(out / 'seeds.csv') as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 7 * len(labels)
    assert list(rows[0])[:5] == ['strategy', 'env_seed', 'agent_seed', 'final_regret',
                                 'optimal_pull_share']
    for label in labels:
        mine = [r for r in rows if r['strategy'] == label]
        assert [int(r['env_seed']) for r in mine] == list(range(7))
        assert all(int(r['agent_seed']) == int(r['env_seed']) + 1_000_000 for r in mine)
        assert all(sum(int(r[f'pulls_arm_{a}']) for a in range(3)) == 150 for r in mine)
        assert np.mean([float(r['final_regret']) for r in mine]) == pytest.approx(
            float(summary[label]['mean_regret']), abs=1e-3)
    # The per-seed share of optimal pulls is the pulls of the best arm (1) over T.
    assert all(float(r['optimal_pull_share']) == pytest.approx(int(r['pulls_arm_1']) / 150,
                                                               abs=1e-6)
               for r in rows)
    assert '%|' not in proc.stderr, 'no progress bars when not on a terminal'


def run_on_terminal(args, timeout=300):
    """Runs ``python -m args`` with stdout and stderr on a pseudo-terminal; returns (exit
    status, everything it wrote)."""
    master, slave = pty.openpty()
    # A fresh pseudo-terminal is 0 columns wide: progress bars would be empty.
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack('HHHH', 24, 120, 0, 0))
    proc = subprocess.Popen([sys.executable, '-m'] + args, stdout=slave, stderr=slave,
                            stdin=subprocess.DEVNULL)
    os.close(slave)
    chunks = []
    while True:
        try:
            data = os.read(master, 65536)
        except OSError:      # EIO: the terminal's other end is closed
            break
        if not data:
            break
        chunks.append(data)
    os.close(master)
    return proc.wait(timeout=timeout), b''.join(chunks).decode(errors='replace')


def test_progress_bars_show_on_a_terminal_unless_quiet(tmp_path):
    args = ['rl_experiments.bandit_experiments', '--runs', '3', '--horizon', '300',
            '--strategies', 'greedy,ucb1', '--out', str(tmp_path)]
    code, text = run_on_terminal(args)
    assert code == 0, text
    assert 'strategies' in text and '2/2' in text and 'pull/s' in text
    code, text = run_on_terminal(args + ['--quiet'])
    assert code == 0, text
    assert '%|' not in text and 'regret at T' in text


def test_a_strategy_that_crashes_loses_nothing_of_the_others(tmp_path, monkeypatch, capsys):
    real = bandit_experiments.run_bandits

    def crashing(config, algorithm, parameters, seeds, **kwargs):
        if algorithm == 'ucb1':
            raise RuntimeError('a bug in ucb1')
        return real(config, algorithm, parameters, seeds, **kwargs)

    monkeypatch.setattr(bandit_experiments, 'run_bandits', crashing)
    code = bandit_experiments.main(['--runs', '3', '--horizon', '50', '--strategies',
                                    'greedy,ucb1,thompson', '--out', str(tmp_path), '--quiet'])
    assert code == 1
    err = capsys.readouterr().err
    assert 'ucb1 failed' in err and 'a bug in ucb1' in err
    with open(tmp_path / 'summary.csv') as f:
        assert [r['strategy'] for r in csv.DictReader(f)] == ['greedy', 'thompson']
    assert sorted(p.name for p in tmp_path.iterdir()) == ['regret.csv', 'regret.png',
                                                         'seeds.csv', 'summary.csv']


# --- the figure ------------------------------------------------------------------------------

@pytest.fixture(scope='module')
def bernoulli_results():
    config = BanditConfig(arms=len(STATED_INSTANCE), probs=STATED_INSTANCE, horizon=2000)
    labels = ['greedy', 'ucb1', 'thompson']
    specs = [parse_spec(x) for x in labels] + parse_sweep('ucb1:c=0.5,1')
    results = {s.label: run_bandits(config, s.algorithm, s.parameters, range(20),
                                    label=s.label) for s in specs}
    return config, specs, results


def figure_of(config, specs, results, **options):
    first = next(iter(results.values()))
    return regret_figure(results, specs, lambda t: bounds(first.theta0, t, config), 'test',
                         window=20, **options)


def axes_by_label(fig):
    return {ax.get_label(): ax for ax in fig.axes}


@pytest.mark.parametrize('options', [{}, {'log_regret': True}, {'log_t': True},
                                     {'log_t': True, 'log_regret': True}])
def test_the_figure_shows_the_auer_bound_within_its_axes(bernoulli_results, options):
    config, specs, results = bernoulli_results
    first = next(iter(results.values()))
    lai_robbins, auer = bounds(first.theta0, np.arange(1, config.horizon + 1), config)
    fig = figure_of(config, specs, results, **options)
    axes = axes_by_label(fig)
    low, high = axes['regret'].get_ylim()
    assert high >= auer.max() and low <= auer[auer > 0].min()
    assert high >= lai_robbins.max()
    curves_top = max(r.mean_regret().max() for r in results.values())
    assert high >= curves_top
    if options.get('log_regret'):
        assert axes['regret'].get_yscale() == 'log' and 'zoom' not in axes
    else:   # the bound dwarfs the curves: a second panel shows them alone
        assert axes['zoom'].get_ylim()[1] < auer.max() / 2
        assert axes['zoom'].get_ylim()[1] >= curves_top
    if options.get('log_t'):
        assert axes['regret'].get_xscale() == 'log'
        assert axes['regret'].get_xlim() == (1, config.horizon)
    # The bound is drawn on the regret axes, not clipped off them.
    bound_line, = [ln for ln in axes['regret'].get_lines() if 'Auer' in ln.get_label()]
    assert np.max(bound_line.get_ydata()) <= high


def line_colours(fig):
    return {ln.get_label(): ln.get_color() for ln in axes_by_label(fig)['optimal'].get_lines()}


def test_colours_are_fixed_by_strategy_whatever_subset_runs(bernoulli_results):
    config, specs, results = bernoulli_results
    every = [parse_spec(name) for name in PRESETS]
    all_colours = colours_for(every)
    assert len(set(all_colours.values())) == len(PRESETS), 'one colour per preset'
    for subset in (['thompson'], ['ucb1', 'greedy'], ['constant_step', 'thompson', 'ucb1']):
        colours = colours_for([parse_spec(name) for name in subset])
        assert all(colours[name] == all_colours[name] for name in subset)
    # In the figure: each strategy's line has its family's colour, a sweep gets shades of it.
    fig = figure_of(config, specs, results)
    drawn = line_colours(fig)
    for name in ('greedy', 'ucb1', 'thompson'):
        assert np.allclose(drawn[name], all_colours[name])
    shades = [drawn['ucb1:exploration=0.5'], drawn['ucb1:exploration=1.0']]
    assert len({tuple(c) for c in shades + [drawn['ucb1']]}) == 3
    red = np.array(all_colours['ucb1'])
    for c in shades:   # lighter versions of UCB1's red: mixed with white, hue kept
        mix = (np.array(c) - red) / (1 - red + 1e-12)
        assert np.allclose(mix[red < 1], mix[red < 1][0], atol=1e-6) and mix[0] > 0
    # A sweep alone keeps its family's colour family, the same in any company.
    alone = colours_for(parse_sweep('ucb1:c=0.5,1,2'))
    assert len(set(alone.values())) == 3
    with_others = colours_for([parse_spec('thompson')] + parse_sweep('ucb1:c=0.5,1,2'))
    assert {k: with_others[k] for k in alone} == alone
    assert set(COLOURS) >= set(PRESETS)


@pytest.mark.parametrize('args', [
    ['--strategies', 'epsilon_greedy'],
    # The agent node picks Thompson's model from the env's description as run_bandits does.
    ['--strategies', 'thompson', '--distribution', 'gaussian'],
])
def test_experiments_through_the_nodes_match_in_process(ros_domain, tmp_path, args):
    proc = run(['rl_experiments.bandit_experiments', '--runs', '20', '--horizon', '300',
                '--node-seeds', '20', '--out', str(tmp_path)] + args, env=ros_domain)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    with open(tmp_path / 'nodes.csv') as f:
        rows = list(csv.DictReader(f))
    # Twenty seeds as twenty rows of one env node: every one the in-process run, exactly.
    assert len(rows) == 20 and all(r['same_regret_and_counts'] == 'True' for r in rows)


def test_demo_runs_a_strategy_ends_with_the_table_and_records_the_run(ros_domain, tmp_path):
    # Run where the bag may go: the demo records under ./bags.
    proc = subprocess.run([sys.executable, '-m', 'rl_bringup.bandit_demo', '--strategy',
                           'thompson', '--horizon', '600', '--log-dir', str(tmp_path / 'log'),
                           '--bag', 'bandit_run'], env=ros_domain, cwd=tmp_path,
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    out = proc.stdout
    assert 'cumulative regret' in out and 'pulls/s' in out
    table = out[out.index('true theta'):]
    for arm, theta in enumerate(STATED_INSTANCE):
        assert f'{theta:.3f}' in table
    assert 'final cumulative regret' in out and 'Lai-Robbins' in out and 'Auer' in out
    assert 'identical pulls per arm and regret' in out
    assert 'recording to bags/bandit_run/' in out
    assert 'stopped: agent_node (exit 0), env_node (exit 0), recorder (exit 0)' in out
    final = float(out.split('final cumulative regret ')[1].split()[0])

    # The bag holds the run, arm_values included: analyze sums it up as a bandit run.
    bag = tmp_path / 'bags' / 'bandit_run'
    assert (bag / 'metadata.yaml').exists()
    analysis = run(['rl_bag.bag_cli', 'analyze', str(bag), '-o', str(tmp_path / 'out')])
    assert analysis.returncode == 0, analysis.stderr
    text = analysis.stdout
    assert 'Run kind:             Bandit-v0, thompson' in text
    assert 'theta:                unknown' not in text
    episode_0 = next(line for line in text.splitlines() if '(env 0, episode 0, train)' in line)
    # A line per finished episode, or the "Final regret:" line itself when only one finished
    # (whether the env began another before the demo stopped is a matter of timing).
    assert episode_0.strip().removeprefix('Final regret:').strip().startswith(
        f'{final:.2f} after 600 pulls')
    assert 'Lai-Robbins figure' in episode_0
    assert (tmp_path / 'out' / 'regret.png').exists()


def test_demo_records_nothing_with_no_record(ros_domain, tmp_path):
    proc = subprocess.run([sys.executable, '-m', 'rl_bringup.bandit_demo', '--horizon', '200',
                           '--log-dir', str(tmp_path / 'log'), '--no-record'], env=ros_domain,
                          cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert 'recording to' not in proc.stdout and not (tmp_path / 'bags').exists()
    assert 'stopped: agent_node (exit 0), env_node (exit 0)\n' in proc.stdout


def test_demo_refuses_bad_parameters_naming_them(ros_domain, tmp_path):
    # The checks are the demo's config layer (rl_bringup/test/test_bandit_demo_parameters.py);
    # this is the exit status and the one line, before any node starts.
    proc = run(['rl_bringup.bandit_demo', '--log-dir', str(tmp_path), '--env', 'arms=0'],
               env=ros_domain)
    assert proc.returncode == 2
    assert "invalid parameter 'arms'" in proc.stderr and 'Traceback' not in proc.stderr
