"""The Foxglove layout of a run (``foxglove_layout``), built with the SDK's ``foxglove.layouts``.

A 3D panel looking down on the lake (``map``, ``env_markers``, ``policy_markers``,
``bandit_markers``, in frame ``map``), the learning curve (``episode_stats``: success rate,
return, epsilon), the diagnostics summary and the env's description. Topic names carry the
run's namespace, so a layout is made for one namespace: ``docs/foxglove_layout.json`` is the one
for ``/demo``; ``scripts/ros2 run rl_viz foxglove_layout --namespace /lab1 -o lab1.json`` makes
another.
"""
from __future__ import annotations

import argparse
import json
import sys

import foxglove.layouts as fl

from rl_core.files import write_text_atomic
from rl_msgs_py import contract

DEFAULT_NAMESPACE = '/demo'


def stats_field(namespace: str, field: str) -> str:
    """The FoxQL path of one episode_stats field (of the message's first row)."""
    index = contract.EPISODE_STATS_FIELDS.index(field)
    return f'{contract.qualified(namespace, contract.TOPIC_EPISODE_STATS)}.data[{index}]'


def build_layout(namespace: str = DEFAULT_NAMESPACE) -> fl.Layout:
    markers = fl.BaseRendererRosMarkerTopicSettings(visible=True)
    lake = fl.ThreeDeePanel(title='lake', config=fl.ThreeDeeConfig(
        follow_tf=contract.FRAME_MAP, fixed_frame=contract.FRAME_MAP,
        # Looking straight down on the map (2D), centred on a 4x4 lake.
        camera_state=fl.ThreeDeeCameraState(perspective=False, distance=12.0,
                                            target_offset=(2.0, 2.0, 0.0)),
        topics={
            contract.qualified(namespace, contract.TOPIC_MAP):
                fl.BaseRendererRosOccupancyGridTopicSettings(visible=True, color_mode='map'),
            contract.qualified(namespace, contract.TOPIC_POLICY_MARKERS): markers,
            contract.qualified(namespace, contract.TOPIC_ENV_MARKERS): markers,
            contract.qualified(namespace, contract.TOPIC_BANDIT_MARKERS): markers,
        }))
    curve = fl.PlotPanel(title='learning curve', config=fl.PlotConfig(
        paths=[fl.PlotSeries(value=stats_field(namespace, 'success_rate'),
                             label='success rate'),
               fl.PlotSeries(value=stats_field(namespace, 'epsilon'), label='epsilon')],
        min_y_value=0.0, max_y_value=1.0, show_legend=True))
    diagnostics = fl.DiagnosticsSummaryPanel(title='diagnostics', config=fl.DiagnosticsSummaryConfig(
        topic_to_render=contract.qualified(namespace, contract.TOPIC_DIAGNOSTICS)))
    description = fl.RawMessagesPanel(title='description', config=fl.RawMessagesConfig(
        topic_path=contract.qualified(namespace, contract.TOPIC_DESCRIPTION) + '.data'))
    side = fl.SplitContainer(direction='column', items=[
        fl.SplitItem(proportion=2, content=curve),
        fl.SplitItem(proportion=2, content=diagnostics),
        fl.SplitItem(proportion=1, content=description)])
    return fl.Layout(content=fl.SplitContainer(direction='row', items=[
        fl.SplitItem(proportion=3, content=lake), fl.SplitItem(proportion=2, content=side)]))


def layout_json(namespace: str = DEFAULT_NAMESPACE) -> str:
    """The layout as the file Foxglove imports (indented, ending with a newline)."""
    return json.dumps(json.loads(build_layout(namespace).to_json()), indent=2) + '\n'


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog='foxglove_layout', description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--namespace', default=DEFAULT_NAMESPACE, help='namespace of the run')
    p.add_argument('-o', '--output', help='file to write (default: standard output)')
    args = p.parse_args(argv)
    if not args.namespace.startswith('/'):
        p.error(f'--namespace must be absolute, got {args.namespace!r}')
    text = layout_json(args.namespace)
    if not args.output:
        sys.stdout.write(text)
        return 0
    write_text_atomic(args.output, text)
    print(f'foxglove_layout: wrote {args.output} for {args.namespace}', file=sys.stderr)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
