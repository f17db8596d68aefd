"""Pure conversions of a run onto standard visualization messages, drawn by RViz and Foxglove.

Geometry (frame ``contract.FRAME_MAP``, 1 m per cell): cell ``(r, c)`` of an ``nrow x ncol`` map
(Gymnasium's row ``r``, column ``c``, state ``s = r * ncol + c``) is the square
``x in [c, c + 1]``, ``y in [nrow - 1 - r, nrow - r]``, so row 0 is drawn at the top, as the map
is printed. The messages:

* :func:`encode_map` -- the map as a ``nav_msgs/OccupancyGrid`` (``contract.MAP_CELL_VALUES``).
* :func:`encode_env_markers` -- where the envs' agents stand: one ``SPHERE_LIST`` with a sphere
  per *occupied cell* (coloured by the share of envs there) and, where more than one env
  stands, a text with their number. Its size is bounded by the map, not by the number of envs.
* :func:`encode_policy_markers` -- from a Q-table (states x actions): one ``ARROW`` per
  non-terminal cell for ``argmax_a Q`` (none where all actions are equal: no preference yet),
  one ``CUBE_LIST`` with a cube per non-terminal cell coloured by ``V = max_a Q`` on a viridis
  scale, and V as a text in each such cell.
* :func:`encode_bandit_markers` -- one bar (``CUBE``) per arm in the map plane, its length
  along y the estimate (``BANDIT_BAR_LENGTH`` m per unit), its colour the share of pulls, a
  text with the pulls under it, and optionally a thin line across it at the arm's true value.

Every ``MarkerArray`` starts with a ``DELETEALL``, so each message replaces the previous one
whole. The ``inspect_*`` functions read the messages back (for tests and tools).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point
from nav_msgs.msg import OccupancyGrid
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from rl_msgs_py import contract

# Each grid action as a (row, column) step; FrozenLake's actions 0..3 are LEFT, DOWN, RIGHT, UP.
ACTION_STEPS = {'LEFT': (0, -1), 'DOWN': (1, 0), 'RIGHT': (0, 1), 'UP': (-1, 0)}
FROZEN_LAKE_ACTIONS = ('LEFT', 'DOWN', 'RIGHT', 'UP')
# Cells where an episode ends: no action is drawn there.
TERMINAL_CELLS = 'HG'

# Marker namespaces (RViz and Foxglove list them and can hide each one).
NS_ENVS = 'envs'
NS_ENV_COUNTS = 'env_counts'
NS_GREEDY = 'greedy_action'
NS_VALUE = 'value'
NS_VALUE_TEXT = 'value_text'
NS_ARM = 'arm_estimate'
NS_ARM_PULLS = 'arm_pulls'
NS_ARM_TRUE = 'arm_true_value'

# Heights above the map, so that the layers never hide one another.
_Z_VALUE, _Z_ARROW, _Z_ENV, _Z_TEXT = 0.02, 0.1, 0.35, 0.7
# Bandit bars lie in the map plane (top-down views see them): metres of bar per unit of
# estimate along y, and where the pull counts are written, under the bars.
BANDIT_BAR_LENGTH = 5.0
BANDIT_LABEL_Y = -0.4
# Viridis at 0, 1/4, 1/2, 3/4, 1: dark blue (low V) to yellow (high V).
_VIRIDIS = np.array([(0.267, 0.005, 0.329), (0.229, 0.322, 0.546), (0.128, 0.567, 0.551),
                     (0.369, 0.789, 0.383), (0.993, 0.906, 0.144)])


@dataclass(frozen=True)
class PolicyView:
    """What a policy MarkerArray shows, per state."""
    greedy: dict[int, int]                 # state -> the action its arrow points along
    values: dict[int, float]               # state -> V as written in its cell (rounded)
    value_colors: dict[int, tuple]         # state -> (r, g, b, a) of its cube


@dataclass(frozen=True)
class BanditView:
    estimates: np.ndarray                  # (arms,) bar heights (at least 1 mm tall)
    pulls: np.ndarray                      # (arms,) int64, from the labels
    true_values: np.ndarray | None         # (arms,) or None when not drawn


# --- geometry -------------------------------------------------------------------------------

def _shape(rows: Sequence[str]) -> tuple[int, int]:
    if not rows or not rows[0] or any(len(row) != len(rows[0]) for row in rows):
        raise ValueError('map rows must be non-empty and of equal length')
    unknown = set(''.join(rows)) - set(contract.MAP_CELL_VALUES)
    if unknown:
        raise ValueError(f'unknown map cells {sorted(unknown)}')
    return len(rows), len(rows[0])


def cell_center(state: int, shape: tuple[int, int]) -> tuple[float, float]:
    """The (x, y) centre of a state's cell in FRAME_MAP."""
    nrow, ncol = shape
    r, c = divmod(int(state), ncol)
    return c + 0.5, nrow - 1 - r + 0.5


def cell_of(x: float, y: float, shape: tuple[int, int]) -> int:
    """The state whose cell contains the point (x, y); ValueError if it is off the map."""
    nrow, ncol = shape
    c, r = int(np.floor(x)), nrow - 1 - int(np.floor(y))
    if not (0 <= r < nrow and 0 <= c < ncol):
        raise ValueError(f'point ({x}, {y}) is off the {nrow}x{ncol} map')
    return r * ncol + c


def _marker(ns: str, marker_id: int, kind: int, frame_id: str, stamp: Time | None) -> Marker:
    m = Marker(ns=ns, id=marker_id, type=kind, action=Marker.ADD)
    m.header.frame_id = frame_id
    if stamp is not None:
        m.header.stamp = stamp
    m.pose.orientation.w = 1.0  # identity; an all-zero quaternion is invalid to RViz
    return m


def _delete_all(frame_id: str, stamp: Time | None) -> Marker:
    m = _marker('', 0, Marker.CUBE, frame_id, stamp)
    m.action = Marker.DELETEALL
    return m


def _text(ns: str, marker_id: int, text: str, x: float, y: float, z: float, height: float,
          frame_id: str, stamp: Time | None) -> Marker:
    m = _marker(ns, marker_id, Marker.TEXT_VIEW_FACING, frame_id, stamp)
    m.pose.position.x, m.pose.position.y, m.pose.position.z = float(x), float(y), float(z)
    m.scale.z = height
    m.color = ColorRGBA(r=1.0, g=1.0, b=1.0, a=1.0)
    m.text = text
    return m


def value_colors(values: np.ndarray, value_range: tuple[float, float] | None = None
                 ) -> np.ndarray:
    """(n, 4) RGBA on the viridis scale; ``value_range`` (low, high) defaults to the values'
    own range (all one colour, the middle one, when they are all equal)."""
    values = np.asarray(values, dtype=np.float64)
    if values.size == 0:
        return np.zeros((0, 4))
    low, high = (values.min(), values.max()) if value_range is None else value_range
    t = np.full(values.shape, 0.5) if high - low <= 0 else np.clip(
        (values - low) / (high - low), 0.0, 1.0)
    stops = np.linspace(0.0, 1.0, len(_VIRIDIS))
    rgb = np.stack([np.interp(t, stops, _VIRIDIS[:, k]) for k in range(3)], axis=1)
    return np.concatenate([rgb, np.full((len(values), 1), 0.85)], axis=1)


# --- the map --------------------------------------------------------------------------------

def encode_map(rows: Sequence[str], stamp: Time | None = None,
               frame_id: str = contract.FRAME_MAP) -> OccupancyGrid:
    """The map (rows of S, F, H, G, as in the env description) as an OccupancyGrid."""
    nrow, ncol = _shape(rows)
    grid = OccupancyGrid()
    grid.header.frame_id = frame_id
    if stamp is not None:
        grid.header.stamp = stamp
        grid.info.map_load_time = stamp
    grid.info.resolution = 1.0
    grid.info.width, grid.info.height = ncol, nrow
    grid.info.origin.orientation.w = 1.0
    # OccupancyGrid rows run from y = 0 upwards: its first row is the map's last.
    grid.data = [contract.MAP_CELL_VALUES[cell] for row in reversed(rows) for cell in row]
    return grid


def decode_map(grid: OccupancyGrid) -> tuple[str, ...]:
    """The map rows an OccupancyGrid of :func:`encode_map` shows."""
    letters = {v: k for k, v in contract.MAP_CELL_VALUES.items()}
    ncol, nrow = grid.info.width, grid.info.height
    if grid.info.resolution != 1.0 or len(grid.data) != ncol * nrow:
        raise ValueError(f'not a map grid: resolution {grid.info.resolution}, '
                         f'{len(grid.data)} cells for {ncol}x{nrow}')
    try:
        cells = [letters[v] for v in grid.data]
    except KeyError as exc:
        raise ValueError(f'cell value {exc.args[0]} is no map letter') from None
    return tuple(''.join(cells[i * ncol:(i + 1) * ncol]) for i in reversed(range(nrow)))


# --- where the envs are ---------------------------------------------------------------------

def states_per_cell(rows: Sequence[str], n_states: int) -> int:
    """The states of each map cell: the map's rule (contract: the description's ``map``) is
    that a state's leading factor is its cell, ``cell = state // states_per_cell``
    (FrozenLake, CliffWalking: 1; Taxi: 20, a cell's passenger places x destinations)."""
    shape = _shape(rows)
    cells = shape[0] * shape[1]
    if n_states < cells or n_states % cells:
        raise ValueError(f'{n_states} states on a {shape[0]}x{shape[1]} map: not a whole '
                         f'number per cell')
    return n_states // cells


def encode_env_markers(rows: Sequence[str], states, stamp: Time | None = None,
                       frame_id: str = contract.FRAME_MAP,
                       n_states: int | None = None) -> MarkerArray:
    """Where the envs stand: ``states`` holds the current state of each env (any number), of
    ``n_states`` (None: as many as the map's cells; else each on its cell,
    :func:`states_per_cell`)."""
    shape = _shape(rows)
    cells = shape[0] * shape[1]
    n_states = cells if n_states is None else n_states
    per_cell = states_per_cell(rows, n_states)
    states = np.asarray(states, dtype=np.int64).ravel()
    if states.size and (states.min() < 0 or states.max() >= n_states):
        raise ValueError(f'states must lie in [0, {n_states})')
    counts = np.bincount(states // per_cell, minlength=cells)
    occupied = np.flatnonzero(counts)
    spheres = _marker(NS_ENVS, 0, Marker.SPHERE_LIST, frame_id, stamp)
    spheres.scale.x = spheres.scale.y = spheres.scale.z = 0.5
    spheres.color = ColorRGBA(r=1.0, g=0.35, b=0.1, a=1.0)
    # Orange for a few envs, red where most of them are.
    share = counts[occupied] / max(1, states.size)
    for s, f in zip(occupied.tolist(), share.tolist()):
        x, y = cell_center(s, shape)
        spheres.points.append(Point(x=x, y=y, z=_Z_ENV))
        spheres.colors.append(ColorRGBA(r=1.0, g=float(0.6 * (1.0 - f)), b=0.1, a=1.0))
    markers = [_delete_all(frame_id, stamp), spheres]
    for s in occupied[counts[occupied] > 1].tolist():
        x, y = cell_center(s, shape)
        markers.append(_text(NS_ENV_COUNTS, s, str(int(counts[s])), x, y, _Z_TEXT, 0.3,
                             frame_id, stamp))
    return MarkerArray(markers=markers)


def inspect_env_markers(msg: MarkerArray, rows: Sequence[str]) -> dict[int, int]:
    """state -> number of envs standing there, as the markers show it."""
    shape = _shape(rows)
    counts = {}
    for m in msg.markers:
        if m.ns == NS_ENVS and m.action == Marker.ADD:
            for p in m.points:
                counts[cell_of(p.x, p.y, shape)] = 1
    for m in msg.markers:
        if m.ns == NS_ENV_COUNTS and m.action == Marker.ADD:
            counts[cell_of(m.pose.position.x, m.pose.position.y, shape)] = int(m.text)
    return counts


# --- the greedy policy and V ----------------------------------------------------------------

def encode_policy_markers(rows: Sequence[str], q, stamp: Time | None = None,
                          action_names: Sequence[str] = FROZEN_LAKE_ACTIONS,
                          value_range: tuple[float, float] | None = None,
                          frame_id: str = contract.FRAME_MAP) -> MarkerArray:
    """The greedy action and V = max_a Q of every non-terminal cell of a Q-table (states x
    actions, states numbered as the map's cells). ``action_names`` (the env description's)
    says which way each action moves; ``value_range`` fixes the colour scale (default: the
    range of V over the cells drawn)."""
    shape = _shape(rows)
    q = np.asarray(q, dtype=np.float64)
    if q.ndim != 2 or q.shape[0] != shape[0] * shape[1]:
        raise ValueError(f'a Q-table of shape {q.shape} does not fit a {shape[0]}x{shape[1]} '
                         f'map')
    if q.shape[1] > len(action_names):
        raise ValueError(f'{q.shape[1]} actions but only {len(action_names)} action names')
    try:
        steps = [ACTION_STEPS[name] for name in action_names[:q.shape[1]]]
    except KeyError as exc:
        raise ValueError(f'action {exc.args[0]!r} is no grid move '
                         f'({", ".join(ACTION_STEPS)})') from None
    cells = ''.join(rows)
    states = np.array([s for s, cell in enumerate(cells) if cell not in TERMINAL_CELLS],
                      dtype=np.int64)
    v = q[states].max(axis=1) if states.size else np.zeros(0)
    markers = [_delete_all(frame_id, stamp)]
    cubes = _marker(NS_VALUE, 0, Marker.CUBE_LIST, frame_id, stamp)
    cubes.scale.x = cubes.scale.y = 0.92
    cubes.scale.z = 0.02
    for s, color in zip(states.tolist(), value_colors(v, value_range)):
        x, y = cell_center(s, shape)
        cubes.points.append(Point(x=x, y=y, z=_Z_VALUE))
        cubes.colors.append(ColorRGBA(r=color[0], g=color[1], b=color[2], a=color[3]))
    markers.append(cubes)
    for s, value in zip(states.tolist(), v.tolist()):
        row = q[s]
        x, y = cell_center(s, shape)
        markers.append(_text(NS_VALUE_TEXT, s, f'{value:.2f}', x, y - 0.32, _Z_TEXT, 0.18,
                             frame_id, stamp))
        if row.max() == row.min():
            continue  # nothing learned here yet: no arrow rather than an arbitrary one
        dr, dc = steps[int(np.argmax(row))]
        arrow = _marker(NS_GREEDY, s, Marker.ARROW, frame_id, stamp)
        # Two points: from 0.3 m behind the centre to 0.3 m ahead, along the move.
        arrow.points = [Point(x=x - 0.3 * dc, y=y + 0.3 * dr, z=_Z_ARROW),
                        Point(x=x + 0.3 * dc, y=y - 0.3 * dr, z=_Z_ARROW)]
        # With points, scale is the shaft diameter, the head diameter and the head length.
        arrow.scale.x, arrow.scale.y, arrow.scale.z = 0.08, 0.2, 0.2
        arrow.color = ColorRGBA(r=1.0, g=1.0, b=1.0, a=1.0)
        markers.append(arrow)
    return MarkerArray(markers=markers)


def inspect_policy_markers(msg: MarkerArray, rows: Sequence[str],
                           action_names: Sequence[str] = FROZEN_LAKE_ACTIONS) -> PolicyView:
    """Which cells the policy markers describe, and how."""
    shape = _shape(rows)
    by_step = {ACTION_STEPS[name]: a for a, name in enumerate(action_names)}
    greedy, values, colors = {}, {}, {}
    for m in msg.markers:
        if m.action != Marker.ADD:
            continue
        if m.ns == NS_GREEDY:
            start, end = m.points
            s = cell_of((start.x + end.x) / 2, (start.y + end.y) / 2, shape)
            if cell_of(start.x, start.y, shape) != s:
                raise ValueError(f'the arrow of state {s} starts outside its cell')
            step = (int(np.sign(round(start.y - end.y, 9))),
                    int(np.sign(round(end.x - start.x, 9))))
            greedy[s] = by_step[step]
        elif m.ns == NS_VALUE_TEXT:
            values[cell_of(m.pose.position.x, m.pose.position.y, shape)] = float(m.text)
        elif m.ns == NS_VALUE:
            for p, c in zip(m.points, m.colors):
                colors[cell_of(p.x, p.y, shape)] = (c.r, c.g, c.b, c.a)
    return PolicyView(greedy, values, colors)


# --- bandits ----------------------------------------------------------------------------------

def encode_bandit_markers(estimates, pulls, true_values=None, stamp: Time | None = None,
                          frame_id: str = contract.FRAME_MAP) -> MarkerArray:
    """One bar per arm in the map plane, so a top-down view shows it: arm k's bar stands on
    x in [k + 0.15, k + 0.85] and runs along y from 0 to ``BANDIT_BAR_LENGTH`` x the agent's
    estimate (downwards for a negative one). Its colour is the arm's share of the pulls (blue:
    never, yellow: all), a text under the bar gives the pulls; with ``true_values`` (the env's
    theta, when the caller knows it) a white line across each bar at the arm's true value."""
    estimates = np.asarray(estimates, dtype=np.float64).ravel()
    pulls = np.asarray(pulls, dtype=np.int64).ravel()
    if pulls.shape != estimates.shape:
        raise ValueError(f'{pulls.size} pull counts for {estimates.size} arms')
    if not np.isfinite(estimates).all():
        raise ValueError('estimates must be finite')
    share = pulls / max(1, int(pulls.sum()))
    colors = value_colors(share, (0.0, 1.0))
    markers = [_delete_all(frame_id, stamp)]
    for k, (estimate, n) in enumerate(zip(estimates.tolist(), pulls.tolist())):
        bar = _marker(NS_ARM, k, Marker.CUBE, frame_id, stamp)
        # From 0 to the estimate; never quite empty, so an arm at 0 still shows.
        length = max(abs(estimate) * BANDIT_BAR_LENGTH, 1e-3)
        bar.pose.position.x = k + 0.5
        bar.pose.position.y = np.copysign(length, estimate) / 2
        bar.pose.position.z = _Z_VALUE
        bar.scale.x, bar.scale.y, bar.scale.z = 0.7, length, 0.02
        bar.color = ColorRGBA(r=colors[k, 0], g=colors[k, 1], b=colors[k, 2], a=1.0)
        markers.append(bar)
        markers.append(_text(NS_ARM_PULLS, k, str(int(n)), k + 0.5, BANDIT_LABEL_Y, _Z_TEXT,
                             0.3, frame_id, stamp))
    if true_values is not None:
        true_values = np.asarray(true_values, dtype=np.float64).ravel()
        if true_values.shape != estimates.shape:
            raise ValueError(f'{true_values.size} true values for {estimates.size} arms')
        line = _marker(NS_ARM_TRUE, 0, Marker.LINE_LIST, frame_id, stamp)
        line.scale.x = 0.06
        line.color = ColorRGBA(r=1.0, g=1.0, b=1.0, a=1.0)
        for k, theta in enumerate(true_values.tolist()):
            y = theta * BANDIT_BAR_LENGTH
            line.points += [Point(x=k + 0.05, y=y, z=_Z_ARROW),
                            Point(x=k + 0.95, y=y, z=_Z_ARROW)]
        markers.append(line)
    return MarkerArray(markers=markers)


def inspect_bandit_markers(msg: MarkerArray) -> BanditView:
    bars = sorted((m for m in msg.markers if m.ns == NS_ARM and m.action == Marker.ADD),
                  key=lambda m: m.id)
    labels = {m.id: int(m.text) for m in msg.markers if m.ns == NS_ARM_PULLS}
    estimates = np.array([np.copysign(m.scale.y, m.pose.position.y) / BANDIT_BAR_LENGTH
                          for m in bars])
    pulls = np.array([labels[m.id] for m in bars], dtype=np.int64)
    lines = [m for m in msg.markers if m.ns == NS_ARM_TRUE and m.action == Marker.ADD]
    true_values = np.array([p.y / BANDIT_BAR_LENGTH for p in lines[0].points[::2]]) \
        if lines else None
    return BanditView(estimates, pulls, true_values)
