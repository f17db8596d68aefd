"""What a live view shows for one run: its namespace, its env kind and the region of frame
``map`` to look at. The Foxglove layout (:mod:`rl_viz.layout`) and the RViz config
(:mod:`rl_viz.rviz_config`) are both made from a :class:`View`, so they name the same topics
and centre on the same region.

Two kinds of env are drawn (geometry: :mod:`rl_msgs_py.view_codec`):

* ``grid`` (FrozenLake and other maps): ``map``, ``env_markers`` and ``policy_markers`` over an
  ``nrow x ncol`` map, 1 m per cell, the region ``[0, ncol] x [0, nrow]``;
* ``bandit``: ``bandit_markers``, one bar per arm along y in the map plane, the region
  ``[0, arms] x [label row, BANDIT_BAR_LENGTH]`` (estimates in [0, 1] fill it).
"""
from __future__ import annotations

import argparse
from dataclasses import dataclass

from gymnasium.envs.toy_text.frozen_lake import MAPS

from rl_msgs_py import contract
from rl_msgs_py.view_codec import BANDIT_BAR_LENGTH, BANDIT_LABEL_Y

KINDS = ('grid', 'bandit')
# Room around the region, as a share of its larger side, so its edges and labels show.
MARGIN = 0.15


@dataclass(frozen=True)
class View:
    namespace: str
    kind: str                       # one of KINDS
    width: int                      # grid: columns; bandit: arms
    height: int = 0                 # grid: rows

    def __post_init__(self):
        if not self.namespace.startswith('/'):
            raise ValueError(f'namespace must be absolute, got {self.namespace!r}')
        if self.kind not in KINDS:
            raise ValueError(f'kind must be one of {", ".join(KINDS)}, got {self.kind!r}')
        if self.width < 1 or (self.kind == 'grid' and self.height < 1):
            raise ValueError(f'a {self.kind} view needs a positive size, got '
                             f'{self.width}x{self.height}')

    def topic(self, name: str) -> str:
        return contract.qualified(self.namespace, name)

    def region(self) -> tuple[float, float, float, float]:
        """(x_min, y_min, x_max, y_max) of what is drawn, in frame map."""
        if self.kind == 'grid':
            return 0.0, 0.0, float(self.width), float(self.height)
        return 0.0, BANDIT_LABEL_Y - 0.3, float(self.width), BANDIT_BAR_LENGTH

    def centre(self) -> tuple[float, float]:
        x0, y0, x1, y1 = self.region()
        return (x0 + x1) / 2, (y0 + y1) / 2

    def extent(self) -> float:
        """The side of the square, centred on the region, that a view should show (metres)."""
        x0, y0, x1, y1 = self.region()
        return max(x1 - x0, y1 - y0) * (1 + 2 * MARGIN)

    def marker_topics(self) -> tuple[str, ...]:
        if self.kind == 'grid':
            return (contract.TOPIC_POLICY_MARKERS, contract.TOPIC_ENV_MARKERS)
        return (contract.TOPIC_BANDIT_MARKERS,)


def grid_size(text: str) -> tuple[int, int]:
    """``4x4``, ``8x8`` (Gymnasium's built-in maps) or ``ROWSxCOLS``, as (rows, columns)."""
    if text in MAPS:
        rows = MAPS[text]
        return len(rows), len(rows[0])
    rows, sep, cols = text.partition('x')
    if not sep or not rows.isdigit() or not cols.isdigit():
        raise argparse.ArgumentTypeError(f'a map size is ROWSxCOLS (e.g. 8x8), got {text!r}')
    return int(rows), int(cols)


def add_view_arguments(parser: argparse.ArgumentParser, default_namespace: str) -> None:
    parser.add_argument('--namespace', default=default_namespace,
                        help=f'namespace of the run (default {default_namespace})')
    kind = parser.add_mutually_exclusive_group()
    kind.add_argument('--map', type=grid_size, default=None, metavar='ROWSxCOLS',
                      help='a grid env of this map size (default: 4x4)')
    kind.add_argument('--bandit', type=int, default=None, metavar='ARMS',
                      help='a bandit env with this many arms')


def view_from_arguments(parser: argparse.ArgumentParser, args) -> View:
    try:
        if args.bandit is not None:
            return View(args.namespace, 'bandit', args.bandit)
        rows, cols = args.map or (4, 4)
        return View(args.namespace, 'grid', cols, rows)
    except ValueError as exc:
        parser.error(str(exc))


def grid_view(namespace: str, rows) -> View:
    """The view of a grid env's map (its rows, as in the env's description)."""
    return View(namespace, 'grid', len(rows[0]), len(rows))
