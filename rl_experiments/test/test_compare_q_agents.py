"""The comparison CLI end to end on a tiny grid (in process only)."""
import csv

import pytest

from rl_experiments import compare_q_agents


def test_writes_runs_summary_table_and_plot(tmp_path):
    out = tmp_path / 'compare'
    code = compare_q_agents.main(['--seeds', '2', '--episodes', '100', '--checkpoint-every',
                                  '50', '--learning-rates', '0.5', '--discounts', '0.99',
                                  '--epsilons', '1.0', '--jobs', '1', '--out', str(out)])
    assert code == 0
    with open(out / 'runs.csv') as f:
        runs = list(csv.DictReader(f))
    assert sorted((r['agent'], r['seed']) for r in runs) == [
        ('q_network', '0'), ('q_network', '1'), ('q_table', '0'), ('q_table', '1')]
    assert all(0.0 <= float(r['final_success']) <= 1.0 for r in runs)
    with open(out / 'summary.csv') as f:
        assert len(list(csv.DictReader(f))) == 2
    assert (out / 'summary.md').read_text().count('\n') == 4
    assert (out / 'compare.png').read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'


def test_same_seed_same_row(tmp_path):
    args = ['--seeds', '1', '--episodes', '60', '--learning-rates', '0.1', '--discounts', '0.9',
            '--epsilons', '0.5', '--jobs', '1', '--agents', 'q_network']
    rows = []
    for name in ('a', 'b'):
        compare_q_agents.main(args + ['--out', str(tmp_path / name)])
        with open(tmp_path / name / 'runs.csv') as f:
            rows.append([{k: v for k, v in r.items() if k != 'seconds'}
                         for r in csv.DictReader(f)])
    assert rows[0] == rows[1]


@pytest.mark.parametrize('bad', [['--seeds', '0'], ['--threshold', '1.5'],
                                 ['--agents', 'q_tree'], ['--episodes', '10']])
def test_bad_arguments_exit_2(bad, tmp_path):
    with pytest.raises(SystemExit) as exc:
        compare_q_agents.main(bad + ['--out', str(tmp_path)])
    assert exc.value.code == 2


def test_two_workers_give_the_rows_of_one(tmp_path):
    args = ['--seeds', '2', '--episodes', '40', '--checkpoint-every', '20', '--learning-rates',
            '0.5', '--discounts', '0.9', '--epsilons', '1.0']
    rows = []
    for jobs in ('1', '2'):
        out = tmp_path / jobs
        assert compare_q_agents.main(args + ['--jobs', jobs, '--out', str(out)]) == 0
        with open(out / 'runs.csv') as f:
            rows.append([{k: v for k, v in r.items() if k != 'seconds'}
                         for r in csv.DictReader(f)])
    assert rows[0] == rows[1]
