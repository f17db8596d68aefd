"""The files of a live view: the Foxglove layout and the RViz config of one :class:`View`,
written by the ``foxglove_layout`` and ``rviz_config`` commands and by the demos."""
from __future__ import annotations

import argparse
import os
import sys
from typing import Callable

from rl_core.files import write_text_atomic
from rl_viz import layout, rviz_config
from rl_viz.layout import layout_json
from rl_viz.rviz_config import rviz_text
from rl_viz.views import View, add_view_arguments, view_from_arguments

DEFAULT_NAMESPACE = '/demo'
LAYOUT_FILE, RVIZ_FILE = 'foxglove_layout.json', 'rl_ros2.rviz'


def write_view_files(view: View, directory: str) -> tuple[str, str]:
    """Both files of the view into ``directory``; returns their paths (layout, RViz)."""
    os.makedirs(directory, exist_ok=True)
    paths = os.path.join(directory, LAYOUT_FILE), os.path.join(directory, RVIZ_FILE)
    write_text_atomic(paths[0], layout_json(view))
    write_text_atomic(paths[1], rviz_text(view))
    return paths


def how_to_watch(view: View, paths: tuple[str, str]) -> str:
    """One line for a demo to print: the bridge to start and the files to open."""
    return (f'live view: scripts/ros2 run rl_viz foxglove_bridge --ros-args -r '
            f'__ns:={view.namespace} (Foxglove layout {paths[0]}; RViz: rviz2 -d {paths[1]})')


def generator_main(prog: str, doc: str, render: Callable[[View], str], argv=None) -> int:
    p = argparse.ArgumentParser(prog=prog, description=doc,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    add_view_arguments(p, DEFAULT_NAMESPACE)
    p.add_argument('-o', '--output', help='file to write (default: standard output)')
    args = p.parse_args(argv)
    view = view_from_arguments(p, args)
    text = render(view)
    if not args.output:
        sys.stdout.write(text)
        return 0
    write_text_atomic(args.output, text)
    print(f'{prog}: wrote {args.output} for {view.namespace} ({view.kind})', file=sys.stderr)
    return 0


def foxglove_layout_main(argv=None) -> int:
    return generator_main('foxglove_layout', layout.__doc__, layout_json, argv)


def rviz_config_main(argv=None) -> int:
    return generator_main('rviz_config', rviz_config.__doc__, rviz_text, argv)
