"""Gymnasium spaces as JSON, and how a value of one travels in a row of floats.

The description carries both spaces of an env in this JSON form (README.md, "Spaces"):

    Discrete       {"type": "Discrete", "n": N, "start": s}
    Box            {"type": "Box", "shape": [...], "dtype": "float32", "low": L, "high": H}
    MultiDiscrete  {"type": "MultiDiscrete", "nvec": [...], "start": [...]}
    MultiBinary    {"type": "MultiBinary", "n": [...]}
    Tuple          {"type": "Tuple", "spaces": [space, ...]}
    Dict           {"type": "Dict", "spaces": {key: space, ...}}   (keys in the space's order)

A Box's ``low`` and ``high`` are each one number (every element the same) or a flat list of
``prod(shape)`` numbers in C order; JSON has no infinity, so -inf and +inf are written as the
strings ``"-inf"`` and ``"inf"``. MultiDiscrete ``nvec``/``start`` are flat lists (C order) with
an optional ``shape`` when the space has more than one axis. MultiBinary ``n`` is its shape.

A row (the observation columns of a ``state`` row, the action columns of an action row) is the
space's values in Gymnasium's ``spaces.flatten`` order: a Box's elements in C order, Tuple
components in order, Dict components in key order. One difference, on purpose: a Discrete or
MultiDiscrete value travels as the value itself (one column each), not one-hot, so a Discrete
observation is the one ``observation`` column of contract v2 and tabular learners index by it
(a one-hot Taxi row would be 500 columns). :func:`to_gym_flat` gives Gymnasium's own flat
vector for a learner that wants one-hot.

The size and field logic (:func:`check`, :func:`flat_size`, :func:`field_names`) and the row
conversions (:func:`flatten`, :func:`unflatten`) work on the JSON alone; only :func:`to_json`
and :func:`from_json` import Gymnasium.
"""
from __future__ import annotations

import math
from collections import OrderedDict

import numpy as np

from rl_msgs_py.errors import MALFORMED, OUT_OF_RANGE, ContractError

TYPES = ('Discrete', 'Box', 'MultiDiscrete', 'MultiBinary', 'Tuple', 'Dict')
DISCRETE_TYPES = ('Discrete', 'MultiDiscrete', 'MultiBinary')
BOX_DTYPES = ('float16', 'float32', 'float64', 'int8', 'int16', 'int32', 'int64',
              'uint8', 'uint16', 'uint32', 'uint64')
# The most a foreign space may declare, checked before anything is built for it: columns of a
# row, nesting of Tuple/Dict, components in all, and the largest whole number of a discrete
# component (values travel as float64, exact below 2**53).
MAX_FLAT_SIZE = 1 << 16
MAX_DEPTH = 8
MAX_COMPONENTS = 1024
MAX_DISCRETE = 2 ** 53
INF, NEG_INF = 'inf', '-inf'


# --- JSON <-> Gymnasium ---------------------------------------------------------------------

def _bound_json(values: np.ndarray):
    """One number when every element is the same, else the flat list; +-inf as strings."""
    flat = np.asarray(values, dtype=np.float64).ravel()

    def one(v: float):
        if math.isinf(v):
            return INF if v > 0 else NEG_INF
        return int(v) if v == int(v) and abs(v) < MAX_DISCRETE else float(v)
    if flat.size and (flat == flat[0]).all():
        return one(float(flat[0]))
    return [one(float(v)) for v in flat]


def to_json(space) -> dict:
    """The JSON form of a Gymnasium space (TypeError for a type the contract does not carry)."""
    from gymnasium import spaces as gs
    if isinstance(space, gs.Discrete):
        return {'type': 'Discrete', 'n': int(space.n), 'start': int(space.start)}
    if isinstance(space, gs.Box):
        return {'type': 'Box', 'shape': list(space.shape), 'dtype': str(space.dtype),
                'low': _bound_json(space.low), 'high': _bound_json(space.high)}
    if isinstance(space, gs.MultiDiscrete):
        out = {'type': 'MultiDiscrete', 'nvec': [int(v) for v in space.nvec.ravel()],
               'start': [int(v) for v in space.start.ravel()]}
        if space.nvec.ndim != 1:
            out['shape'] = list(space.nvec.shape)
        return out
    if isinstance(space, gs.MultiBinary):
        return {'type': 'MultiBinary', 'n': [int(v) for v in np.atleast_1d(space.n)]}
    if isinstance(space, gs.Tuple):
        return {'type': 'Tuple', 'spaces': [to_json(s) for s in space.spaces]}
    if isinstance(space, gs.Dict):
        return {'type': 'Dict', 'spaces': {str(k): to_json(s) for k, s in space.spaces.items()}}
    raise TypeError(f'{type(space).__name__} spaces are not carried by the contract (it '
                    f'carries {", ".join(TYPES)})')


def _bound(value, shape, dtype=np.float64) -> np.ndarray:
    def one(v):
        return math.inf if v == INF else -math.inf if v == NEG_INF else float(v)
    if isinstance(value, list):
        return np.array([one(v) for v in value], dtype=np.float64).reshape(shape).astype(dtype)
    return np.full(shape, one(value), dtype=np.float64).astype(dtype)


def box_bounds(body: dict) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) of a (checked) Box, flat in C order, float64 (+-inf where unbounded)."""
    size = flat_size(body)
    return _bound(body['low'], (size,)), _bound(body['high'], (size,))


def from_json(body: dict):
    """The Gymnasium space ``body`` describes (checked first: ContractError if it is not one)."""
    check(body)
    return _build(body)


def _build(body: dict):
    from gymnasium import spaces as gs
    kind = body['type']
    if kind == 'Discrete':
        return gs.Discrete(body['n'], start=body.get('start', 0))
    if kind == 'Box':
        shape, dtype = tuple(body['shape']), np.dtype(body['dtype'])
        return gs.Box(_bound(body['low'], shape, dtype), _bound(body['high'], shape, dtype),
                      shape, dtype=dtype)
    if kind == 'MultiDiscrete':
        shape = tuple(body.get('shape') or (len(body['nvec']),))
        start = body.get('start') or [0] * len(body['nvec'])
        return gs.MultiDiscrete(np.array(body['nvec'], dtype=np.int64).reshape(shape),
                                start=np.array(start, dtype=np.int64).reshape(shape))
    if kind == 'MultiBinary':
        n = body['n']
        return gs.MultiBinary(n[0] if len(n) == 1 else list(n))
    if kind == 'Tuple':
        return gs.Tuple([_build(s) for s in body['spaces']])
    return gs.Dict(OrderedDict((k, _build(s)) for k, s in body['spaces'].items()))


# --- checking a foreign space ----------------------------------------------------------------

def _whole(value, what: str, low: int, high: int) -> int:
    if not isinstance(value, int) or isinstance(value, bool):
        raise ContractError(MALFORMED, f'space {what} {value!r:.40} is not a whole number')
    if not low <= value <= high:
        raise ContractError(OUT_OF_RANGE, f'space {what} {value} outside [{low}, {high}]')
    return value


def _shape(value, what: str) -> int:
    """The number of elements of a shape list, bounded while it is read."""
    if not isinstance(value, list) or len(value) > MAX_DEPTH:
        raise ContractError(MALFORMED, f'space {what} must be a list of at most {MAX_DEPTH} '
                                       f'whole numbers')
    size = 1
    for d in value:
        size *= _whole(d, what, 1, MAX_FLAT_SIZE)
        if size > MAX_FLAT_SIZE:
            raise ContractError(OUT_OF_RANGE, f'space {what} {value} has more than '
                                              f'{MAX_FLAT_SIZE} elements')
    return size


def _number(v) -> float:
    if v in (INF, NEG_INF):
        return math.inf if v == INF else -math.inf
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ContractError(MALFORMED, f'space bound {v!r:.40} is not a number, "inf" or '
                                       f'"-inf"')
    return float(v)


def _check_bound(value, size: int, what: str) -> None:
    if isinstance(value, list):
        if len(value) != size:
            raise ContractError(MALFORMED, f'space {what} has {len(value)} values for '
                                           f'{size} elements')
        for v in value:
            _number(v)
    else:
        _number(value)


def _int_list(value, what: str, size: int, low: int) -> None:
    if not isinstance(value, list) or len(value) != size:
        raise ContractError(MALFORMED, f'space {what} must be a list of {size} whole numbers')
    for v in value:
        _whole(v, what, low, MAX_DISCRETE)


def check(body, max_size: int = MAX_FLAT_SIZE, max_n: int = MAX_DISCRETE) -> int:
    """The row size of the JSON space ``body`` after checking that it is one, within bounds:
    at most ``max_size`` columns, a Discrete of at most ``max_n`` values, nesting and component
    counts bounded; every size is bounded before anything of that size is read or built.
    Raises ContractError (malformed or out_of_range) otherwise."""
    budget = [MAX_COMPONENTS]
    size = _check(body, 0, budget, max_n)
    if size > max_size:
        raise ContractError(OUT_OF_RANGE, f'a space of {size} columns, more than the '
                                          f'{max_size} accepted')
    return size


def _check(body, depth: int, budget: list, max_n: int) -> int:
    if not isinstance(body, dict):
        raise ContractError(MALFORMED, 'a space must be a JSON object')
    if depth > MAX_DEPTH:
        raise ContractError(MALFORMED, f'spaces nested deeper than {MAX_DEPTH}')
    budget[0] -= 1
    if budget[0] < 0:
        raise ContractError(OUT_OF_RANGE, f'more than {MAX_COMPONENTS} spaces')
    kind = body.get('type')
    if kind not in TYPES:
        raise ContractError(MALFORMED, f'space type {kind!r:.40} is none of {", ".join(TYPES)}')
    if kind == 'Discrete':
        if 'n' not in body:
            raise ContractError(MALFORMED, 'space is Discrete without n')
        _whole(body['n'], 'Discrete n', 1, max_n)
        start = body.get('start', 0)
        _whole(start, 'Discrete start', -MAX_DISCRETE, MAX_DISCRETE)
        return 1
    if kind == 'Box':
        size = _shape(body.get('shape'), 'Box shape')
        if body.get('dtype') not in BOX_DTYPES:
            raise ContractError(MALFORMED, f'Box dtype {body.get("dtype")!r:.40} is none of '
                                           f'{", ".join(BOX_DTYPES)}')
        _check_bound(body.get('low'), size, 'Box low')
        _check_bound(body.get('high'), size, 'Box high')
        return size
    if kind == 'MultiDiscrete':
        nvec = body.get('nvec')
        size = _shape(body['shape'], 'MultiDiscrete shape') if 'shape' in body else \
            _shape([len(nvec)] if isinstance(nvec, list) and nvec else None,
                   'MultiDiscrete nvec')
        _int_list(nvec, 'MultiDiscrete nvec', size, 1)
        if body.get('start') is not None:
            if not isinstance(body['start'], list) or len(body['start']) != size:
                raise ContractError(MALFORMED, f'space MultiDiscrete start must be a list of '
                                               f'{size} whole numbers')
            for v in body['start']:
                _whole(v, 'MultiDiscrete start', -MAX_DISCRETE, MAX_DISCRETE)
        return size
    if kind == 'MultiBinary':
        return _shape(body.get('n'), 'MultiBinary n')
    children = body.get('spaces')
    if kind == 'Tuple':
        if not isinstance(children, list) or not children:
            raise ContractError(MALFORMED, 'Tuple spaces must be a non-empty list')
        items = children
    else:
        if not isinstance(children, dict) or not children:
            raise ContractError(MALFORMED, 'Dict spaces must be a non-empty object')
        for key in children:
            if len(key) > 64:
                raise ContractError(MALFORMED, 'Dict keys are at most 64 characters')
        items = list(children.values())
    if len(items) > MAX_COMPONENTS:
        raise ContractError(OUT_OF_RANGE, f'more than {MAX_COMPONENTS} spaces')
    total = 0
    for child in items:
        total += _check(child, depth + 1, budget, max_n)
        if total > MAX_FLAT_SIZE:
            raise ContractError(OUT_OF_RANGE, f'a space of more than {MAX_FLAT_SIZE} columns')
    return total


# --- sizes, names, rows ---------------------------------------------------------------------

def _children(body: dict) -> list[tuple[str, dict]]:
    if body['type'] == 'Tuple':
        return [(str(i), s) for i, s in enumerate(body['spaces'])]
    return list(body['spaces'].items())


def _shape_of(body: dict) -> tuple[int, ...]:
    kind = body['type']
    if kind == 'Discrete':
        return ()
    if kind == 'Box':
        return tuple(body['shape'])
    if kind == 'MultiDiscrete':
        return tuple(body.get('shape') or (len(body['nvec']),))
    return tuple(body['n'])


def flat_size(body: dict) -> int:
    """Columns of a row of this (checked) space."""
    if body['type'] in ('Tuple', 'Dict'):
        return sum(flat_size(s) for _, s in _children(body))
    return math.prod(_shape_of(body))


def field_names(body: dict, prefix: str = 'observation') -> list[str]:
    """The name of each column of a row: ``prefix`` for a one-value space, ``prefix_i`` for
    element i of a 1-D one (``prefix_i_j`` with more axes), ``prefix_<index or key>...`` for
    Tuple and Dict components."""
    if body['type'] in ('Tuple', 'Dict'):
        return [name for key, s in _children(body) for name in field_names(s, f'{prefix}_{key}')]
    shape = _shape_of(body)
    if shape == () or shape == (1,):
        return [prefix]
    return [f'{prefix}_' + '_'.join(map(str, index)) for index in np.ndindex(*shape)]


def is_discrete(body: dict) -> bool:
    """Every column holds a whole number (Discrete, MultiDiscrete, MultiBinary, nested)."""
    if body['type'] in ('Tuple', 'Dict'):
        return all(is_discrete(s) for _, s in _children(body))
    return body['type'] in DISCRETE_TYPES


def describe(body: dict) -> str:
    """A short human name: ``Discrete(16)``, ``Box(float32, [4])``, ``Tuple(Discrete(32), ...)``."""
    kind = body['type']
    if kind == 'Discrete':
        return f'Discrete({body["n"]})' if not body.get('start') else \
            f'Discrete({body["n"]}, start={body["start"]})'
    if kind == 'Box':
        return f'Box({body["dtype"]}, {list(body["shape"])})'
    if kind == 'MultiDiscrete':
        return f'MultiDiscrete({body["nvec"]})'
    if kind == 'MultiBinary':
        return f'MultiBinary({body["n"]})'
    inner = ', '.join(describe(s) if kind == 'Tuple' else f'{k}: {describe(s)}'
                      for k, s in _children(body))
    return f'{kind}({inner})'


def flatten(body: dict, values, num: int | None = None) -> np.ndarray:
    """Rows of float64 for ``values`` of the space: one value (``num`` None: a 1-D row) or a
    batch of ``num`` values as a Gymnasium vector env gives them (a Tuple of batched arrays, a
    Dict of them; a (num, k) array)."""
    if num is None:
        return flatten(body, _batch_of_one(body, values), 1)[0]
    if body['type'] == 'Tuple':
        parts = [flatten(s, values[i], num) for i, s in enumerate(body['spaces'])]
        return np.concatenate(parts, axis=1)
    if body['type'] == 'Dict':
        parts = [flatten(s, values[k], num) for k, s in body['spaces'].items()]
        return np.concatenate(parts, axis=1)
    return np.asarray(values, dtype=np.float64).reshape(num, -1)


def _batch_of_one(body: dict, value):
    if body['type'] == 'Tuple':
        return tuple(_batch_of_one(s, value[i]) for i, s in enumerate(body['spaces']))
    if body['type'] == 'Dict':
        return {k: _batch_of_one(s, value[k]) for k, s in body['spaces'].items()}
    return np.asarray(value)[None]


def _dtype(body: dict):
    if body['type'] == 'Box':
        return np.dtype(body['dtype'])
    return np.dtype(np.int8) if body['type'] == 'MultiBinary' else np.dtype(np.int64)


def unflatten(body: dict, rows: np.ndarray, batched: bool = False):
    """The space's values from rows made by :func:`flatten`: one 1-D row gives one value
    (a Discrete as a numpy int64, a Box as an array of its dtype and shape, a tuple, a dict in
    key order); ``batched`` (a (num, k) array) gives them batched as a vector env does."""
    rows = np.asarray(rows, dtype=np.float64)
    if body['type'] == 'Discrete':   # most toy envs: one column, the value (a client's step)
        values = rows[..., 0].astype(np.int64)
        return values if batched else values[()]
    if not batched:
        return _unbatch_one(body, unflatten(body, rows[None], True))
    out, _ = _unflatten(body, rows, 0)
    return out


def _unflatten(body: dict, rows: np.ndarray, at: int):
    if body['type'] == 'Tuple':
        parts = []
        for s in body['spaces']:
            part, at = _unflatten(s, rows, at)
            parts.append(part)
        return tuple(parts), at
    if body['type'] == 'Dict':
        parts = {}
        for k, s in body['spaces'].items():
            parts[k], at = _unflatten(s, rows, at)
        return parts, at
    size = flat_size(body)
    block = rows[:, at:at + size].reshape((rows.shape[0],) + _shape_of(body))
    return block.astype(_dtype(body)), at + size


def _unbatch_one(body: dict, batch):
    if body['type'] == 'Tuple':
        return tuple(_unbatch_one(s, batch[i]) for i, s in enumerate(body['spaces']))
    if body['type'] == 'Dict':
        return OrderedDict((k, _unbatch_one(s, batch[k])) for k, s in body['spaces'].items())
    return batch[0]


def to_gym_flat(body: dict, row: np.ndarray) -> np.ndarray:
    """Gymnasium's own ``spaces.flatten`` vector of one row (Discrete one-hot), float64."""
    parts, at = [], 0
    _gym_flat(body, np.asarray(row, dtype=np.float64), at, parts)
    return np.concatenate(parts) if parts else np.zeros(0)


def _gym_flat(body: dict, row: np.ndarray, at: int, parts: list) -> int:
    kind = body['type']
    if kind in ('Tuple', 'Dict'):
        for _, s in _children(body):
            at = _gym_flat(s, row, at, parts)
        return at
    size = flat_size(body)
    block = row[at:at + size]
    if kind == 'Discrete':
        hot = np.zeros(body['n'])
        hot[int(block[0]) - body.get('start', 0)] = 1.0
        parts.append(hot)
    elif kind == 'MultiDiscrete':
        start = np.asarray(body.get('start') or [0] * size)
        for v, n, s in zip(block, body['nvec'], start):
            hot = np.zeros(n)
            hot[int(v) - int(s)] = 1.0
            parts.append(hot)
    else:
        parts.append(block.copy())
    return at + size


def contains(body: dict, rows: np.ndarray) -> np.ndarray:
    """Per row of a (num, k) array: every value lies in the space (bounds, whole numbers,
    Discrete ranges). What an env checks of an action row before it is applied."""
    rows = np.asarray(rows, dtype=np.float64)
    ok = np.isfinite(rows).all(axis=1)
    _contains(body, rows, 0, ok)
    return ok


def _contains(body: dict, rows: np.ndarray, at: int, ok: np.ndarray) -> int:
    kind = body['type']
    if kind in ('Tuple', 'Dict'):
        for _, s in _children(body):
            at = _contains(s, rows, at, ok)
        return at
    size = flat_size(body)
    block = rows[:, at:at + size]
    if kind == 'Box':
        low, high = _bound(body['low'], (size,)), _bound(body['high'], (size,))
        with np.errstate(invalid='ignore'):
            ok &= ((block >= low) & (block <= high)).all(axis=1)
    else:
        if kind == 'Discrete':
            low, n = np.array([body.get('start', 0)]), np.array([body['n']])
        elif kind == 'MultiDiscrete':
            n = np.asarray(body['nvec'])
            low = np.asarray(body.get('start') or [0] * size)
        else:
            low, n = np.zeros(size), np.full(size, 2)
        with np.errstate(invalid='ignore'):
            ok &= ((block == np.floor(block)) & (block >= low) & (block < low + n)).all(axis=1)
    return at + size
