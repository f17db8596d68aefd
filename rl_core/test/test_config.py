from dataclasses import dataclass

import pytest

from rl_core.config import ConfigError, ValidatedConfig, param


@dataclass(frozen=True)
class Example(ValidatedConfig):
    rate: float = param(0.5, 'A rate.', low=0.0, high=1.0, low_open=True)
    count: int = param(3, 'A count.', low=1, high=10)
    name: str = param('a', 'A name.', choices=('a', 'b'))
    flag: bool = param(True, 'A flag.')
    rows: tuple[str, ...] = param(('x',), 'Rows.')


def test_defaults_are_valid_and_immutable():
    cfg = Example()
    assert cfg.as_dict() == {'rate': 0.5, 'count': 3, 'name': 'a', 'flag': True, 'rows': ['x']}
    with pytest.raises(Exception):
        cfg.rate = 0.7


@pytest.mark.parametrize('kw,name', [
    ({'rate': 0.0}, 'rate'), ({'rate': 1.5}, 'rate'), ({'rate': float('nan')}, 'rate'),
    ({'count': 0}, 'count'), ({'count': 2.5}, 'count'), ({'count': True}, 'count'),
    ({'name': 'c'}, 'name'), ({'flag': 'maybe'}, 'flag'), ({'rows': 'abc'}, 'rows'),
])
def test_bad_values_name_the_parameter(kw, name):
    with pytest.raises(ConfigError) as err:
        Example(**kw)
    assert err.value.name == name and f"'{name}'" in str(err.value)


def test_ints_are_accepted_for_floats_and_replace_validates():
    assert Example(rate=1).rate == 1.0
    with pytest.raises(ConfigError):
        Example().replace(count=11)
