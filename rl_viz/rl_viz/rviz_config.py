"""The RViz config of a run (``rviz_config``): ``rviz2 -d FILE`` shows what its env draws.

Fixed frame ``map``, a top-down orthographic view centred on the region of the
:class:`rl_viz.views.View` and scaled to fit it, and the displays of its topics: for a grid
env the ``Map`` display of ``map`` and ``MarkerArray`` displays of ``policy_markers`` and
``env_markers``; for a bandit the ``MarkerArray`` of ``bandit_markers``. A latched topic is
subscribed transient local (an RViz started late still gets it), the others volatile; all
reliable, as their publishers offer. ``docs/rl_ros2.rviz`` is the one for ``/demo`` (4x4),
``docs/rl_ros2_bandit.rviz`` the bandit demo's; ``scripts/ros2 run rl_viz rviz_config
--namespace /lab1 --map 8x8 -o lab1.rviz`` makes another. The demos write theirs into their
log directory.
"""
from __future__ import annotations


import yaml
from rclpy.qos import DurabilityPolicy

from rl_msgs_py import contract, view_codec
from rl_viz.views import View

WINDOW = (1200, 800)          # width, height in pixels
# The height of the 3D view in a window of WINDOW (the rest: tool bar, status bar).
VIEW_PIXELS = 700
# Marker namespaces each MarkerArray display lists (all shown).
MARKER_NAMESPACES = {
    contract.TOPIC_POLICY_MARKERS: ('greedy policy and V', (
        view_codec.NS_GREEDY, view_codec.NS_VALUE, view_codec.NS_VALUE_TEXT)),
    contract.TOPIC_ENV_MARKERS: ('envs', (view_codec.NS_ENVS, view_codec.NS_ENV_COUNTS)),
    contract.TOPIC_BANDIT_MARKERS: ('bandit arms', (
        view_codec.NS_ARM, view_codec.NS_ARM_PULLS, view_codec.NS_ARM_TRUE)),
}


def topic_qos(view: View, name: str) -> dict:
    """RViz's topic property: the contract's durability, reliable, keep last 1."""
    latched = contract.TOPICS[name][1].durability == DurabilityPolicy.TRANSIENT_LOCAL
    return {'Depth': 1, 'Durability Policy': 'Transient Local' if latched else 'Volatile',
            'History Policy': 'Keep Last', 'Reliability Policy': 'Reliable',
            'Value': view.topic(name)}


def displays(view: View) -> list[dict]:
    out = []
    if view.kind == 'grid':
        out.append({
            'Alpha': 1, 'Class': 'rviz_default_plugins/Map', 'Color Scheme': 'map',
            'Draw Behind': True, 'Enabled': True, 'Name': 'lake',
            'Topic': topic_qos(view, contract.TOPIC_MAP),
            'Update Topic': {'Depth': 5, 'Durability Policy': 'Volatile',
                             'History Policy': 'Keep Last', 'Reliability Policy': 'Reliable',
                             'Value': view.topic(contract.TOPIC_MAP) + '_updates'},
            'Use Timestamp': False, 'Value': True})
    for name in view.marker_topics():
        title, namespaces = MARKER_NAMESPACES[name]
        out.append({'Class': 'rviz_default_plugins/MarkerArray', 'Enabled': True,
                    'Name': title, 'Namespaces': {ns: True for ns in namespaces},
                    'Topic': topic_qos(view, name), 'Value': True})
    return out


def build_config(view: View) -> dict:
    x, y = view.centre()
    return {
        'Panels': [
            {'Class': 'rviz_common/Displays', 'Name': 'Displays',
             'Property Tree Widget': {'Expanded': ['/Global Options1'], 'Splitter Ratio': 0.5},
             'Tree Height': 400},
            {'Class': 'rviz_common/Views', 'Name': 'Views', 'Splitter Ratio': 0.5}],
        'Visualization Manager': {
            'Class': '', 'Displays': displays(view), 'Enabled': True,
            'Global Options': {'Background Color': '48; 48; 48',
                               'Fixed Frame': contract.FRAME_MAP, 'Frame Rate': 30},
            'Name': 'root',
            'Tools': [{'Class': 'rviz_default_plugins/MoveCamera'},
                      {'Class': 'rviz_default_plugins/Select'}],
            'Value': True,
            'Views': {
                # Angle 0: x to the right, y up; Scale: pixels per metre.
                'Current': {'Angle': 0, 'Class': 'rviz_default_plugins/TopDownOrtho',
                            'Enable Stereo Rendering': {'Value': False},
                            'Invert Z Axis': False, 'Name': 'Current View',
                            'Near Clip Distance': 0.01,
                            'Scale': round(VIEW_PIXELS / view.extent(), 1),
                            'Target Frame': '<Fixed Frame>',
                            'Value': 'TopDownOrtho (rviz_default_plugins)',
                            'X': x, 'Y': y},
                'Saved': None}},
        'Window Geometry': {'Displays': {'collapsed': False},
                            'Height': WINDOW[1], 'Width': WINDOW[0]},
    }


def rviz_text(view: View) -> str:
    return yaml.safe_dump(build_config(view), sort_keys=False, default_flow_style=False)
