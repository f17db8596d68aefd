"""The RViz config shows the run's map and markers with QoS that match their publishers, from a
top-down view centred on what the env draws; docs/ holds the demos' configs."""
import os

import pytest
import yaml

from rl_msgs_py import contract
from rl_viz.rviz_config import VIEW_PIXELS, build_config, rviz_text
from rl_viz.views import View

DOCS = os.path.join(os.path.dirname(__file__), '..', '..', 'docs')
DOCS_CONFIGS = {'rl_ros2.rviz': View('/demo', 'grid', 4, 4),
                'rl_ros2_bandit.rviz': View('/bandit_demo', 'bandit', 10)}
LATCHED = {contract.TOPIC_MAP, contract.TOPIC_POLICY_MARKERS, contract.TOPIC_BANDIT_MARKERS}


@pytest.mark.parametrize('name', sorted(DOCS_CONFIGS))
def test_docs_configs_are_the_generated_ones(name):
    with open(os.path.join(DOCS, name), encoding='utf-8') as f:
        text = f.read()
    assert text == rviz_text(DOCS_CONFIGS[name]), \
        f'regenerate docs/{name} with scripts/ros2 run rl_viz rviz_config'
    assert yaml.safe_load(text) == build_config(DOCS_CONFIGS[name])


def displays(view: View) -> dict:
    config = yaml.safe_load(rviz_text(view))['Visualization Manager']
    assert config['Global Options']['Fixed Frame'] == contract.FRAME_MAP
    return {d['Topic']['Value']: d for d in config['Displays']}


def test_grid_config_shows_the_map_and_markers_of_its_namespace():
    shown = displays(View('/lab1', 'grid', 8, 8))
    assert shown['/lab1/' + contract.TOPIC_MAP]['Class'] == 'rviz_default_plugins/Map'
    for name in (contract.TOPIC_POLICY_MARKERS, contract.TOPIC_ENV_MARKERS):
        assert shown['/lab1/' + name]['Class'] == 'rviz_default_plugins/MarkerArray'
    assert set(shown) == {f'/lab1/{t}' for t in (
        contract.TOPIC_MAP, contract.TOPIC_POLICY_MARKERS, contract.TOPIC_ENV_MARKERS)}


def test_bandit_config_shows_the_arms_of_its_namespace():
    shown = displays(View('/bandit_demo', 'bandit', 10))
    assert list(shown) == ['/bandit_demo/bandit_markers']
    assert shown['/bandit_demo/bandit_markers']['Enabled'] is True


@pytest.mark.parametrize('view', [View('/demo', 'grid', 4, 4), View('/bandit_demo', 'bandit', 3)],
                         ids=['grid', 'bandit'])
def test_qos_matches_the_publishers(view):
    for name, display in displays(view).items():
        topic = display['Topic']
        # A latched topic reaches a late RViz only with a transient-local request.
        assert topic['Durability Policy'] == ('Transient Local' if name.rsplit('/', 1)[1]
                                              in LATCHED else 'Volatile'), name
        assert topic['Reliability Policy'] == 'Reliable'


@pytest.mark.parametrize('view', [View('/demo', 'grid', 4, 4), View('/demo', 'grid', 8, 8),
                                  View('/bandit_demo', 'bandit', 10)],
                         ids=['4x4', '8x8', 'bandit'])
def test_view_is_top_down_on_the_centre_and_fits_the_region(view):
    current = build_config(view)['Visualization Manager']['Views']['Current']
    assert current['Class'] == 'rviz_default_plugins/TopDownOrtho' and current['Angle'] == 0
    x0, y0, x1, y1 = view.region()
    assert (current['X'], current['Y']) == ((x0 + x1) / 2, (y0 + y1) / 2)
    # Scale is pixels per metre: the region's larger side fits in the view, and fills most of it.
    side = max(x1 - x0, y1 - y0) * current['Scale']
    assert VIEW_PIXELS / 2 < side < VIEW_PIXELS
