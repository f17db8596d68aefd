"""The analysis of the committed sample bag agrees with the agent's own episode statistics."""
import csv
import subprocess
import sys
from pathlib import Path

import numpy as np
from rosbags.highlevel import AnyReader

SAMPLE = Path(__file__).resolve().parents[1] / 'bags' / 'sample'


def agent_statistics():
    """Every episode_stats row, decoded by rosbags, with its field names from the layout."""
    rows = []
    with AnyReader([SAMPLE]) as reader:
        conns = [c for c in reader.connections if c.topic.endswith('/episode_stats')]
        for c, _, raw in reader.messages(conns):
            msg = reader.deserialize(raw, c.msgtype)
            names = msg.layout.dim[1].label.split(',')
            for row in np.asarray(msg.data).reshape(-1, len(names)):
                rows.append(dict(zip(names, row.tolist())))
    return rows


def test_sample_analysis_writes_every_output_and_matches_the_agent(tmp_path):
    result = subprocess.run([sys.executable, '-m', 'rl_bag.bag_cli', 'analyze', str(SAMPLE),
                             '-o', str(tmp_path)], capture_output=True, text=True,
                            timeout=300)
    assert result.returncode == 0, result.stderr
    for name in ('learning_curve.png', 'q_table.png'):
        assert (tmp_path / name).read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    with open(tmp_path / 'episodes.csv') as f:
        table = list(csv.DictReader(f))
    agent = agent_statistics()
    assert len(table) == len(agent) >= 200
    for ours, theirs in zip(table, agent):
        assert int(ours['episode_id']) == int(theirs['episode_id'])
        assert float(ours['return']) == theirs['return']
        assert int(ours['length']) == int(theirs['length'])
        assert float(ours['success_rate']) == theirs['success_rate']
        assert (ours['mode'] == 'eval') == bool(theirs['evaluation'])
    summary = (tmp_path / 'summary.txt').read_text()
    train = [r for r in agent if not r['evaluation']]
    evals = [r for r in agent if r['evaluation']]
    assert f'Episodes:             {len(agent)} ({len(train)} train, {len(evals)} eval)' \
        in summary
    # The headline: success over every evaluation episode, with its standard error...
    wins = sum(r['return'] > 0 for r in evals)
    p = wins / len(evals)
    assert (f'Success rate:         {p:.3f} ± {(p * (1 - p) / len(evals)) ** 0.5:.3f} over all '
            f'{len(evals)} evaluation episodes ({wins} reached the goal') in summary
    # ...then the agent's own running rate.
    assert f'train {train[-1]["success_rate"]:.3f}, eval {evals[-1]["success_rate"]:.3f}' \
        in summary
    assert 'Run kind:             FrozenLake-v1' in summary
    assert f'Steps:                {int(sum(r["length"] for r in agent))} ' in summary
    assert 'Lost messages:        none' in summary and 'File state:           complete' \
        in summary


def test_the_docs_show_what_analyze_prints_of_the_sample(tmp_path):
    """docs/recording.md's `bag analyze bags/sample` excerpt, line for line (the bag is
    committed, so every figure of it is fixed; only the output directory differs)."""
    text = (SAMPLE.parents[1] / 'docs' / 'recording.md').read_text(encoding='utf-8')
    command = '$ scripts/ros2 bag analyze bags/sample\n'
    shown = text[text.index(command) + len(command):].split('```')[0]
    result = subprocess.run([sys.executable, '-m', 'rl_bag.bag_cli', 'analyze', 'bags/sample',
                             '-o', str(tmp_path)], capture_output=True, text=True,
                            timeout=300, cwd=SAMPLE.parents[1])
    assert result.returncode == 0, result.stderr
    assert result.stdout.replace(f'{tmp_path}/', 'results/sample/') == shown
