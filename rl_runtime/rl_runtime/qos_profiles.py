"""QoS profiles as rosbag2 (Jazzy, metadata version 9) stores and adapts them, and rclpy's.

A profile is kept with rmw's policy *names* (``keep_last``, ``reliable``, ...), the form the
version-9 YAML uses; the nodes convert to and from rclpy's ``QoSProfile`` at the edge.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import yaml
from rclpy.duration import Duration
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile,
                       ReliabilityPolicy)



# rmw enum values, in the order rmw defines them (the index is the integer value).
HISTORY = ('system_default', 'keep_last', 'keep_all', 'unknown')
RELIABILITY = ('system_default', 'reliable', 'best_effort', 'unknown', 'best_available')
DURABILITY = ('system_default', 'transient_local', 'volatile', 'unknown', 'best_available')
LIVELINESS = ('system_default', 'automatic', 'manual_by_node', 'manual_by_topic', 'unknown',
              'best_available')

# RMW_DURATION_INFINITE as {sec, nsec}; rmw's "unspecified" is {0, 0}.
INFINITE = (9223372036, 854775807)
INFINITE_NS = 0x7FFF_FFFF_FFFF_FFFF
# Foxy-era "infinities" some RMWs reported; rosbag2 reads them as infinite.
_OLD_INFINITES = {(0x7FFFFFFF, 0xFFFFFFFF), (0x7FFFFFFF, 0x7FFFFFFF), divmod(INFINITE_NS, 10**9)}


def duration_from_ns(ns: int) -> tuple[int, int]:
    if ns >= INFINITE_NS:
        return INFINITE
    return divmod(int(ns), 10**9)


def duration_to_ns(duration: tuple[int, int]) -> int:
    if tuple(duration) == INFINITE or tuple(duration) in _OLD_INFINITES:
        return INFINITE_NS
    return int(duration[0]) * 10**9 + int(duration[1])


@dataclass(frozen=True)
class Qos:
    history: str = 'keep_last'
    depth: int = 10
    reliability: str = 'reliable'
    durability: str = 'volatile'
    deadline: tuple[int, int] = INFINITE
    lifespan: tuple[int, int] = INFINITE
    liveliness: str = 'system_default'
    liveliness_lease_duration: tuple[int, int] = INFINITE
    avoid_ros_namespace_conventions: bool = False

    def to_node(self) -> dict:
        """The yaml-cpp node rosbag2 writes for one profile (version 9: policy names)."""
        return {
            'history': self.history,
            'depth': int(self.depth),
            'reliability': self.reliability,
            'durability': self.durability,
            'deadline': {'sec': self.deadline[0], 'nsec': self.deadline[1]},
            'lifespan': {'sec': self.lifespan[0], 'nsec': self.lifespan[1]},
            'liveliness': self.liveliness,
            'liveliness_lease_duration': {'sec': self.liveliness_lease_duration[0],
                                          'nsec': self.liveliness_lease_duration[1]},
            'avoid_ros_namespace_conventions': bool(self.avoid_ros_namespace_conventions),
        }

    @classmethod
    def from_node(cls, node: dict) -> 'Qos':
        """Reads either form rosbag2 ever wrote: integers (version <= 8) or names (9)."""
        def policy(key, names):
            value = node.get(key, names[0])
            if isinstance(value, bool):
                raise ValueError(f'QoS {key}: {value!r}')
            if isinstance(value, int):
                if not 0 <= value < len(names):
                    raise ValueError(f'QoS {key}: {value!r} out of range')
                return names[value]
            if value not in names:
                raise ValueError(f'QoS {key}: unknown policy {value!r}')
            return value

        def duration(key):
            value = node.get(key) or {'sec': INFINITE[0], 'nsec': INFINITE[1]}
            pair = (int(value.get('sec', 0)), int(value.get('nsec', 0)))
            return INFINITE if pair in _OLD_INFINITES else pair

        return cls(history=policy('history', HISTORY), depth=int(node.get('depth', 0)),
                   reliability=policy('reliability', RELIABILITY),
                   durability=policy('durability', DURABILITY),
                   deadline=duration('deadline'), lifespan=duration('lifespan'),
                   liveliness=policy('liveliness', LIVELINESS),
                   liveliness_lease_duration=duration('liveliness_lease_duration'),
                   avoid_ros_namespace_conventions=bool(
                       node.get('avoid_ros_namespace_conventions', False)))

    @property
    def latched(self) -> bool:
        return self.durability == 'transient_local'


def serialize_profiles(profiles) -> str:
    """The ``offered_qos_profiles`` string of an MCAP channel (``YAML::Dump`` of the list)."""
    return yaml_dump([p.to_node() for p in profiles])


def parse_profiles(text: str) -> list[Qos]:
    if not text:
        return []
    node = yaml.safe_load(text)
    if not isinstance(node, list):
        raise ValueError('offered_qos_profiles is not a list')
    return [Qos.from_node(n) for n in node]


def adapt_request_to_offers(offers) -> Qos:
    """rosbag2's subscription profile for a set of publishers: reliable only if every one is,
    transient_local only if every one is (so every publisher matches and latched messages of
    all-latched topics are received). ``depth`` is left for the caller to choose."""
    offers = list(offers)
    if not offers:
        return Qos()
    reliable = all(p.reliability == 'reliable' for p in offers)
    latched = all(p.durability == 'transient_local' for p in offers)
    return Qos(reliability='reliable' if reliable else 'best_effort',
               durability='transient_local' if latched else 'volatile')


def _compatibility_key(p: Qos):
    return (p.reliability, p.durability, p.deadline, p.liveliness, p.liveliness_lease_duration)


def adapt_offer_to_recorded_offers(profiles, depth: int = 10) -> Qos:
    """rosbag2's publisher profile at playback: the recorded one when all recorded publishers
    agree on every policy that matters for matching, else the default; history is keep_last."""
    profiles = list(profiles)
    if not profiles or len({_compatibility_key(p) for p in profiles}) != 1:
        return Qos(depth=depth)
    return replace(profiles[0], history='keep_last', depth=depth)


# ------------------------------------------------------------------------------------------------
# Conversions between rclpy's QoSProfile and :class:`rl_runtime.qos_profiles.Qos` (the node side).

def _name(names, value) -> str:
    index = int(value)
    return names[index] if 0 <= index < len(names) else 'unknown'


def from_rclpy(profile: QoSProfile) -> Qos:
    return Qos(history=_name(HISTORY, profile.history), depth=int(profile.depth),
               reliability=_name(RELIABILITY, profile.reliability),
               durability=_name(DURABILITY, profile.durability),
               deadline=duration_from_ns(profile.deadline.nanoseconds),
               lifespan=duration_from_ns(profile.lifespan.nanoseconds),
               liveliness=_name(LIVELINESS, profile.liveliness),
               liveliness_lease_duration=duration_from_ns(
                   profile.liveliness_lease_duration.nanoseconds),
               avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions))


def _known(names, value: str) -> int:
    # An endpoint may report 'unknown'; ask for the system default instead.
    return 0 if value in ('unknown', 'manual_by_node') else names.index(value)


def to_rclpy(qos: Qos) -> QoSProfile:
    history = _known(HISTORY, qos.history) or HistoryPolicy.KEEP_LAST.value
    return QoSProfile(
        history=HistoryPolicy(history), depth=max(1, int(qos.depth)),
        reliability=ReliabilityPolicy(_known(RELIABILITY, qos.reliability)),
        durability=DurabilityPolicy(_known(DURABILITY, qos.durability)),
        deadline=Duration(nanoseconds=duration_to_ns(qos.deadline)),
        lifespan=Duration(nanoseconds=duration_to_ns(qos.lifespan)),
        liveliness=LivelinessPolicy(_known(LIVELINESS, qos.liveliness)),
        liveliness_lease_duration=Duration(
            nanoseconds=duration_to_ns(qos.liveliness_lease_duration)),
        avoid_ros_namespace_conventions=qos.avoid_ros_namespace_conventions)


# YAML laid out the way rosbag2's yaml-cpp emitter lays it out, through a PyYAML Dumper.
#
# rosbag2 serialises its metadata (metadata.yaml, the ``rosbag2`` MCAP metadata record, the
# ``offered_qos_profiles`` channel metadata) with yaml-cpp; matching its layout keeps our bags
# indistinguishable from ``ros2 bag record`` output. What differs from PyYAML's defaults: block
# sequences are indented under their key, null is ``~``, strings that cannot stay plain are
# double-quoted, lines are never folded, and there is no trailing newline (``YAML::Dump``).

class Rosbag2Dumper(yaml.SafeDumper):

    def increase_indent(self, flow=False, indentless=False):
        # yaml-cpp indents a block sequence under its mapping key; PyYAML would not.
        return super().increase_indent(flow, False)

    def choose_scalar_style(self):
        style = super().choose_scalar_style()
        return '"' if style == "'" else style


Rosbag2Dumper.add_representer(
    type(None), lambda dumper, _: dumper.represent_scalar('tag:yaml.org,2002:null', '~'))


def yaml_dump(node) -> str:
    """Like ``YAML::Dump``: block style, insertion order, no trailing newline."""
    text = yaml.dump(node, Dumper=Rosbag2Dumper, default_flow_style=False, sort_keys=False,
                     indent=2, width=1 << 30, allow_unicode=True)
    return text[:-1] if text.endswith('\n') else text
