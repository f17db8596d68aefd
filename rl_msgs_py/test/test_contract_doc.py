"""rl_msgs_py/README.md is the contract: its topic and QoS tables say what contract.py says."""
import os
import re

import pytest
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

from rl_msgs_py import contract

README = os.path.join(os.path.dirname(__file__), '..', 'README.md')


def table_after(heading_text: str) -> list[list[str]]:
    """The rows of the first Markdown table after a line containing ``heading_text``."""
    lines = open(README, encoding='utf-8').read().splitlines()
    start = next(i for i, line in enumerate(lines) if heading_text in line)
    rows = []
    for line in lines[start + 1:]:
        if line.startswith('|'):
            cells = [c.strip() for c in line.strip('|').split('|')]
            if not set(''.join(cells)) <= set('-: '):
                rows.append(cells)
        elif rows:
            break
    return rows[1:]   # without the header row


def test_every_topic_of_the_readme_is_the_contracts_with_its_type_and_qos():
    documented = {}
    for name, msg_type, _, qos, _ in table_after('## Topics and services'):
        name = name.strip('`')
        if msg_type.startswith('`std_srvs') or msg_type.startswith('`rcl_interfaces'):
            continue
        package, message = re.match(r'`(\w+)/(\w+)`', msg_type).groups()
        documented[name] = (f'{package}/msg/{message}', qos)
    assert set(documented) == set(contract.TOPICS)
    for name, (type_name, qos) in contract.TOPICS.items():
        assert documented[name][0] == type_name, name
        assert contract.QOS_PROFILES[documented[name][1]] is qos, name


@pytest.mark.parametrize('row', table_after('QoS profiles'), ids=lambda r: r[0])
def test_the_qos_table_is_the_contracts(row):
    name, reliability, durability, history = row
    qos = contract.QOS_PROFILES[name]
    assert reliability == {ReliabilityPolicy.RELIABLE: 'reliable',
                           ReliabilityPolicy.BEST_EFFORT: 'best effort'}[qos.reliability]
    assert durability == {DurabilityPolicy.VOLATILE: 'volatile',
                          DurabilityPolicy.TRANSIENT_LOCAL: 'transient local'}[qos.durability]
    assert history.startswith(f'keep last {qos.depth}')


def test_the_documented_fields_and_headers_are_the_contracts():
    text = open(README, encoding='utf-8').read()
    for fields in (contract.state_fields(1), contract.REWARD_FIELDS, contract.ACTION_FIELDS,
                   contract.EPISODE_STATS_FIELDS, contract.REGRET_FIELDS,
                   contract.STREAM_HEADER_FIELDS, contract.ACTION_HEADER_FIELDS,
                   contract.MODEL_HEADER_FIELDS):
        assert ', '.join(fields) in text, fields
    assert f'version {contract.CONTRACT_VERSION})' in text
    for reason in contract.REJECTION_REASONS:
        assert f'`{reason}`' in text, reason


def test_qualified_names_join_a_namespace_and_a_name_once():
    from rl_msgs_py.contract import qualified
    assert qualified('/lab1', 'state') == '/lab1/state'
    assert qualified('/lab1/', 'state') == '/lab1/state'
    assert qualified('/', 'state') == qualified('', 'state') == '/state'
    assert qualified('/a/b', 'env_node') == '/a/b/env_node'
