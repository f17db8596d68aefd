"""The Foxglove layout shows the topics of the run's namespace and env kind, its camera looks
down on what the env draws, and docs/ holds the demos' layouts."""
import json
import os

import pytest

from rl_msgs_py import contract
from rl_viz.layout import build_layout, layout_json
from rl_viz.views import View

DOCS = os.path.join(os.path.dirname(__file__), '..', '..', 'docs')
# docs/ file -> the view it is the layout of (the demos' defaults).
DOCS_LAYOUTS = {'foxglove_layout.json': View('/demo', 'grid', 4, 4),
                'foxglove_layout_bandit.json': View('/bandit_demo', 'bandit', 10)}


def panels(node):
    if node.get('type') == 'panel':
        yield node
    for item in node.get('items', ()):
        yield from panels(item['content'])


def by_type(view: View) -> dict:
    """Panel type -> its config; the plots by their titles (``Plot <title>``)."""
    layout = json.loads(build_layout(view).to_json())
    return {p['panelType'] + (f' {p["title"]}' if p['panelType'] == 'Plot' else ''):
            p['config'] for p in panels(layout['content'])}


@pytest.mark.parametrize('name', sorted(DOCS_LAYOUTS))
def test_docs_layouts_are_the_generated_ones(name):
    with open(os.path.join(DOCS, name), encoding='utf-8') as f:
        assert f.read() == layout_json(DOCS_LAYOUTS[name]), \
            f'regenerate docs/{name} with scripts/ros2 run rl_viz foxglove_layout'


def test_grid_layout_shows_the_lake_the_learning_curve_and_the_diagnostics():
    config = by_type(View('/lab1', 'grid', 4, 4))
    lake = config['ThreeDee']
    assert lake['followTf'] == contract.FRAME_MAP
    assert set(lake['topics']) == {f'/lab1/{t}' for t in (
        contract.TOPIC_MAP, contract.TOPIC_ENV_MARKERS, contract.TOPIC_POLICY_MARKERS)}
    success = contract.EPISODE_STATS_FIELDS.index('success_rate')
    assert config['Plot learning curve']['paths'][0]['value'] == \
        f'/lab1/episode_stats.data[{success}]'
    assert config['DiagnosticsSummary']['topicToRender'] == '/lab1/diagnostics'


def test_bandit_layout_shows_the_arms_and_the_regret_of_its_namespace():
    config = by_type(View('/bandit_demo', 'bandit', 10))
    assert set(config['ThreeDee']['topics']) == {'/bandit_demo/bandit_markers'}
    regret = contract.REGRET_FIELDS.index('cumulative_regret')
    assert config['Plot cumulative regret']['paths'][0]['value'] == \
        f'/bandit_demo/regret.data[{regret}]'
    assert config['DiagnosticsSummary']['topicToRender'] == '/bandit_demo/diagnostics'


@pytest.mark.parametrize('view', [View('/demo', 'grid', 4, 4), View('/demo', 'grid', 8, 8),
                                  View('/bandit_demo', 'bandit', 10)],
                         ids=['4x4', '8x8', 'bandit'])
def test_camera_looks_down_on_the_centre_and_shows_the_whole_region(view):
    camera = by_type(view)['ThreeDee']['cameraState']
    # 2D (straight down), x to the right: Foxglove's orthographic camera shows `distance`
    # metres from the bottom of the panel to its top.
    assert camera['perspective'] is False and camera['thetaOffset'] == 0.0
    x0, y0, x1, y1 = view.region()
    assert camera['targetOffset'] == [(x0 + x1) / 2, (y0 + y1) / 2, 0.0]
    assert max(x1 - x0, y1 - y0) < camera['distance'] < 2 * max(x1 - x0, y1 - y0)


@pytest.mark.parametrize('view', [View('/cliff', 'grid', 12, 4),
                                  View('/bandit_demo', 'bandit', 10)], ids=['grid', 'bandit'])
def test_every_layout_plots_the_episode_returns(view):
    returns = contract.EPISODE_STATS_FIELDS.index('return')
    assert by_type(view)['Plot episode returns']['paths'] == [
        {'value': f'{view.namespace}/episode_stats.data[{returns}]', 'label': 'return',
         **{k: v for k, v in by_type(view)['Plot episode returns']['paths'][0].items()
            if k not in ('value', 'label')}}]
