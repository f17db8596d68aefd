"""Conversions between rclpy's QoSProfile and :class:`rl_bag.qos.Qos` (the node side)."""
from __future__ import annotations

from rclpy.duration import Duration
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile,
                       ReliabilityPolicy)

from rl_bag.qos import DURABILITY, HISTORY, LIVELINESS, RELIABILITY, Qos, duration_from_ns, \
    duration_to_ns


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

