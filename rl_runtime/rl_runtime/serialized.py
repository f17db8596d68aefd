"""Recorded bytes back into what they mean: rclpy's own deserialiser, then the contract's codec.

Nothing here parses CDR or a message layout: :func:`deserialize` hands the bytes and the type
named by the MCAP schema to ``rclpy.serialization.deserialize_message``, and :func:`decode`
hands the message to one of ``rl_msgs_py.codec``'s ``decode_*`` functions, the same ones the
nodes use, so a bag decodes exactly as the live topic did.
"""
from __future__ import annotations

import importlib
import json

from rclpy.serialization import deserialize_message

from rl_msgs_py import codec


class DecodeError(ValueError):
    """Bytes that are not a message of the type their channel names, or break the contract."""


def import_message_type(type_name: str):
    """The Python class of ``pkg/msg/Type``."""
    package, kind, name = type_name.split('/')
    return getattr(importlib.import_module(f'{package}.{kind}'), name)


def deserialize(data: bytes, type_name: str):
    try:
        msg_type = import_message_type(type_name)
    except (ImportError, AttributeError, ValueError):
        raise DecodeError(f'message type {type_name!r} is not installed') from None
    try:
        return deserialize_message(data, msg_type)
    except Exception as exc:  # noqa: BLE001 - rclpy raises RMWError (a RuntimeError) or others
        raise DecodeError(f'not a valid {type_name} ({exc})') from None


def decode(data: bytes, type_name: str, decoder):
    """``decoder(deserialize(data, type_name))``, e.g. ``decoder=codec.decode_q_table``."""
    try:
        return decoder(deserialize(data, type_name))
    except codec.ContractError as exc:
        raise DecodeError(str(exc)) from None


def decode_description(data: bytes, type_name: str = 'std_msgs/msg/String') -> dict:
    """The env's description. One written under another contract version is still read: it is
    JSON that names its own ``contract_version``, and the analysis needs only its names."""
    msg = deserialize(data, type_name)
    try:
        return codec.decode_description(msg)
    except codec.ContractError as exc:
        try:
            body = json.loads(msg.data)
        except ValueError:
            body = None
        if isinstance(body, dict) and 'contract_version' in body:
            return body
        raise DecodeError(str(exc)) from None


# ------------------------------------------------------------------------------------------------
# Subscriptions their owner polls (the recorder, the live-view bridge) instead of a callback per
# message: the executor never runs them (:class:`rl_runtime.hot_path.HotGroup`), the owner takes
# what waits on them as bytes.

def never_called(message, info=None) -> None:  # pragma: no cover - never run
    """The callback of a subscription in a :class:`rl_runtime.hot_path.HotGroup`."""


def take_serialized(subscription, limit: int | None = None) -> list[tuple[bytes, dict]]:
    """Up to ``limit`` (None: all) messages waiting on a ``raw=True`` subscription, oldest
    first, each as ``(cdr bytes, message info)``; the info holds the middleware's
    ``received_timestamp``, the publisher's ``source_timestamp`` and its
    ``publication_sequence_number``. The recorder and the live-view bridge take this way."""
    out = []
    with subscription.handle:
        while limit is None or len(out) < limit:
            message = subscription.handle.take_message(subscription.msg_type, True)
            if message is None:
                break
            out.append(message)
    return out
