"""The Foxglove layout shows the contract's topics, and docs/ holds the one for /demo."""
import json
import os

from rl_msgs_py import contract
from rl_viz.layout import build_layout, layout_json

DOCS_LAYOUT = os.path.join(os.path.dirname(__file__), '..', '..', 'docs', 'foxglove_layout.json')


def panels(node):
    if node.get('type') == 'panel':
        yield node
    for item in node.get('items', ()):
        yield from panels(item['content'])


def test_docs_layout_is_the_generated_one():
    with open(DOCS_LAYOUT, encoding='utf-8') as f:
        assert f.read() == layout_json('/demo'), \
            'regenerate: scripts/ros2 run rl_viz foxglove_layout -o docs/foxglove_layout.json'


def test_layout_shows_the_lake_the_learning_curve_and_the_diagnostics():
    layout = json.loads(build_layout('/lab1').to_json())
    by_type = {p['panelType']: p['config'] for p in panels(layout['content'])}
    lake = by_type['ThreeDee']
    assert lake['followTf'] == contract.FRAME_MAP
    assert set(lake['topics']) == {f'/lab1/{t}' for t in (
        contract.TOPIC_MAP, contract.TOPIC_ENV_MARKERS, contract.TOPIC_POLICY_MARKERS,
        contract.TOPIC_BANDIT_MARKERS)}
    success = contract.EPISODE_STATS_FIELDS.index('success_rate')
    assert by_type['Plot']['paths'][0]['value'] == f'/lab1/episode_stats.data[{success}]'
    assert by_type['DiagnosticsSummary']['topicToRender'] == '/lab1/diagnostics'
