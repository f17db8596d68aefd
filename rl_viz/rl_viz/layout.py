"""The Foxglove layout of a run (``foxglove_layout``), built with the SDK's ``foxglove.layouts``.

A 3D panel looking straight down (2D camera) on frame ``map``, centred on what the env draws
(:class:`rl_viz.views.View`): a grid env's map, policy and envs, or a bandit's bars; a plot (a
grid env's success rate and epsilon from ``episode_stats``, a bandit's cumulative regret from
``regret``), any env's episode returns, the diagnostics summary and the env's description. Topic names carry the run's
namespace, so a layout is made for one namespace and env kind: ``docs/foxglove_layout.json`` is
the one for ``/demo`` (4x4), ``docs/foxglove_layout_bandit.json`` the bandit demo's
(``/bandit_demo``, 10 arms); ``scripts/ros2 run rl_viz foxglove_layout --namespace /lab1 --map
8x8 -o lab1.json`` makes another. The demos write theirs into their log directory.
"""
from __future__ import annotations

import json

import foxglove.layouts as fl

from rl_msgs_py import contract
from rl_viz.views import View


def row_field(view: View, topic: str, fields: tuple[str, ...], field: str) -> str:
    """The message path of one field of a batched message's first row."""
    return f'{view.topic(topic)}.data[{fields.index(field)}]'


def plot(view: View) -> fl.PlotPanel:
    if view.kind == 'bandit':
        return fl.PlotPanel(title='cumulative regret', config=fl.PlotConfig(
            paths=[fl.PlotSeries(value=row_field(view, contract.TOPIC_REGRET,
                                                 contract.REGRET_FIELDS, 'cumulative_regret'),
                                 label='cumulative regret')],
            min_y_value=0.0, show_legend=True))
    stats = (contract.TOPIC_EPISODE_STATS, contract.EPISODE_STATS_FIELDS)
    return fl.PlotPanel(title='learning curve', config=fl.PlotConfig(
        paths=[fl.PlotSeries(value=row_field(view, *stats, 'success_rate'),
                             label='success rate'),
               fl.PlotSeries(value=row_field(view, *stats, 'epsilon'), label='epsilon')],
        min_y_value=0.0, max_y_value=1.0, show_legend=True))


def returns_plot(view: View) -> fl.PlotPanel:
    """Any env's episode returns, as its episodes end (one point per ``episode_stats``
    message: its first row)."""
    stats = (contract.TOPIC_EPISODE_STATS, contract.EPISODE_STATS_FIELDS)
    return fl.PlotPanel(title='episode returns', config=fl.PlotConfig(
        paths=[fl.PlotSeries(value=row_field(view, *stats, 'return'), label='return')],
        show_legend=True))


def build_layout(view: View) -> fl.Layout:
    markers = fl.BaseRendererRosMarkerTopicSettings(visible=True)
    topics = {view.topic(name): markers for name in view.marker_topics()}
    if view.kind == 'grid':
        topics[view.topic(contract.TOPIC_MAP)] = fl.BaseRendererRosOccupancyGridTopicSettings(
            visible=True, color_mode='map')
    cx, cy = view.centre()
    lake = fl.ThreeDeePanel(title='bandit arms' if view.kind == 'bandit' else 'lake',
                            config=fl.ThreeDeeConfig(
        follow_tf=contract.FRAME_MAP, fixed_frame=contract.FRAME_MAP,
        # The 2D camera looks straight down; theta 0 puts x to the right and y up, and its
        # distance is the height shown.
        camera_state=fl.ThreeDeeCameraState(perspective=False, distance=view.extent(),
                                            theta_offset=0.0, target_offset=(cx, cy, 0.0)),
        topics=dict(sorted(topics.items()))))
    diagnostics = fl.DiagnosticsSummaryPanel(title='diagnostics', config=fl.DiagnosticsSummaryConfig(
        topic_to_render=view.topic(contract.TOPIC_DIAGNOSTICS)))
    description = fl.RawMessagesPanel(title='description', config=fl.RawMessagesConfig(
        topic_path=view.topic(contract.TOPIC_DESCRIPTION) + '.data'))
    side = fl.SplitContainer(direction='column', items=[
        fl.SplitItem(proportion=2, content=plot(view)),
        fl.SplitItem(proportion=2, content=returns_plot(view)),
        fl.SplitItem(proportion=2, content=diagnostics),
        fl.SplitItem(proportion=1, content=description)])
    return fl.Layout(content=fl.SplitContainer(direction='row', items=[
        fl.SplitItem(proportion=3, content=lake), fl.SplitItem(proportion=2, content=side)]))


def layout_json(view: View) -> str:
    """The layout as the file Foxglove imports (indented, ending with a newline)."""
    return json.dumps(json.loads(build_layout(view).to_json()), indent=2) + '\n'
