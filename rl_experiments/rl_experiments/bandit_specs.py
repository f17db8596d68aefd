"""Strategies as named on the experiments' command line: presets, parameters, sweeps.

- ``NAME``: a preset of :data:`PRESETS` (``epsilon_decay``, ``optimistic``, ...) or a strategy
  of the agent node (``optimistic_greedy``, ...) with its defaults; a name that is both is the
  preset.
- ``NAME:PARAM=VALUE,PARAM=VALUE``: that, with parameters changed (``ucb1:c=1.5``,
  ``epsilon_greedy:epsilon=0.05,epsilon_schedule=decay``). Each value is parsed by its field's
  type and checked by the strategy's config, so a bad one is a ``ConfigError`` naming it.
- a sweep ``NAME:PARAM=V1,V2,...``: one strategy per value.

A strategy's label is its name followed by the parameters changed, under their own names
(``ucb1:exploration=1.5``); its family, the name, picks its colour in the plots.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from rl_agent_node.bandits import STRATEGIES
from rl_core.config import ConfigError, type_name
from rl_experiments.bandit_runs import PRESETS

# Short names a spec may use for a parameter (the docs' symbols): c for UCB1's exploration.
ALIASES = {'ucb1': {'c': 'exploration'}}


class SpecError(ValueError):
    """A strategy spec that names no strategy or is not NAME[:PARAM=VALUE,...]."""


@dataclass(frozen=True)
class StrategySpec:
    label: str
    family: str            # the preset or strategy named: what the colour is keyed by
    algorithm: str         # the agent node's strategy
    parameters: dict       # every parameter given (the preset's, then the spec's)
    changed: tuple = ()    # (parameter, value) pairs the spec changed, in its order

    def parameters_text(self) -> str:
        return ' '.join(f'{k}={v}' for k, v in self.parameters.items())


def known_names() -> str:
    others = [n for n in STRATEGIES if n not in PRESETS]
    return ', '.join(list(PRESETS) + others)


def resolve_name(name: str) -> tuple[str, dict]:
    """(algorithm, parameters) for a preset or strategy name."""
    if name in PRESETS:
        algorithm, parameters = PRESETS[name]
        return algorithm, dict(parameters)
    if name in STRATEGIES:
        return name, {}
    raise SpecError(f'unknown strategy {name!r}; known: {known_names()}')


def parse_value(algorithm: str, name: str, text: str):
    """``text`` as a value of ``algorithm``'s parameter ``name`` (its canonical name, value)."""
    name = ALIASES.get(algorithm, {}).get(name, name)
    fields = {f.name: f for f in dataclasses.fields(STRATEGIES[algorithm][0])}
    if name not in fields:
        raise ConfigError(name, f'{algorithm} has no such parameter; its parameters: '
                                f'{", ".join(fields) or "none"}')
    kind, text = type_name(fields[name]), text.strip()
    try:
        if kind == 'float':
            return name, float(text)
        if kind == 'int':
            return name, int(text)
        if kind == 'bool':
            if text.lower() not in ('true', 'false'):
                raise ValueError(text)
            return name, text.lower() == 'true'
    except ValueError:
        raise ConfigError(name, f'expected a {kind}, got {text!r}') from None
    return name, text


def _split(text: str) -> tuple[str, str]:
    name, _, rest = text.strip().partition(':')
    if not name:
        raise SpecError(f'{text!r}: expected NAME[:PARAM=VALUE,...]')
    return name.strip(), rest


def _assignment(item: str, spec: str) -> tuple[str, str]:
    key, sep, value = item.partition('=')
    if not sep or not key.strip() or not value.strip():
        raise SpecError(f'{spec!r}: expected PARAM=VALUE, got {item!r}')
    return key.strip(), value


def make_spec(family: str, changes: list[tuple[str, object]]) -> StrategySpec:
    """The spec of ``family`` with ``changes``, validated by the strategy's config."""
    algorithm, parameters = resolve_name(family)
    parameters.update(changes)
    STRATEGIES[algorithm][0](**parameters)     # ConfigError names a bad value
    label = family + (':' + ','.join(f'{k}={v}' for k, v in changes) if changes else '')
    return StrategySpec(label, family, algorithm, parameters, tuple(changes))


def parse_spec(text: str) -> StrategySpec:
    """``NAME`` or ``NAME:PARAM=VALUE,PARAM=VALUE``."""
    family, rest = _split(text)
    algorithm = resolve_name(family)[0]
    changes = {}
    for item in filter(str.strip, rest.split(',')) if rest else ():
        key, value = parse_value(algorithm, *_assignment(item, text))
        changes[key] = value
    return make_spec(family, list(changes.items()))


def parse_sweep(text: str) -> list[StrategySpec]:
    """``NAME:PARAM=V1,V2,...``: one spec per value, in order."""
    family, rest = _split(text)
    algorithm = resolve_name(family)[0]
    key, values = _assignment(rest, text) if rest else (None, '')
    if key is None:
        raise SpecError(f'{text!r}: a sweep is NAME:PARAM=V1,V2,...')
    parsed = [parse_value(algorithm, key, v) for v in values.split(',') if v.strip()]
    specs = [make_spec(family, [kv]) for kv in parsed]
    if len({s.label for s in specs}) < len(specs):
        raise SpecError(f'{text!r}: a value is repeated')
    return specs
