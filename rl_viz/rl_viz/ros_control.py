"""The parameters and services of the bridge's namespace, for Foxglove clients (the protocol's
``parameters``, ``parametersSubscribe`` and ``services`` capabilities).

* A parameter is named ``<node full name>.<parameter>`` (``/demo/agent_node.mode``), as the ROS
  ``foxglove_bridge`` names them; ROS node names hold no dots, so the first dot splits. Get and
  set go through each node's own parameter services (rcl_interfaces), so a node's
  ``on_set_parameters`` check, lock and WARN line apply as for ``ros2 param set``; a value is
  converted to the parameter's declared type (Foxglove sends ``1`` for ``1.0``). Changes
  announced on ``/parameter_events`` go to the clients subscribed to them.
* Every service of the namespace but the nodes' parameter and type-description services is
  advertised, with its request and response ``ros2msg`` definitions and encoding ``cdr``; a call
  is decoded, made with rclpy and its response encoded back.

The SDK calls these from its own threads and waits for the answer: a call waits at most
``timeout`` seconds for a node, while the node's executor completes the futures.
"""
from __future__ import annotations

import base64
import re
import threading
import time
from dataclasses import dataclass

import foxglove
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType, ParameterValue
from rclpy.parameter import parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient
from rclpy.serialization import deserialize_message, serialize_message

from rl_runtime.serialized import import_message_type
from rl_runtime.msgdefs import SEPARATOR, msg_dependencies, share_directory

SERVICE_ENCODING = 'cdr'
POLL = 0.005      # seconds between looks at a pending call
# Services the protocol's parameters capability already covers, or that only tools use.
HIDDEN_SERVICE_TYPES = frozenset({
    'rcl_interfaces/srv/DescribeParameters', 'rcl_interfaces/srv/GetParameters',
    'rcl_interfaces/srv/GetParameterTypes', 'rcl_interfaces/srv/ListParameters',
    'rcl_interfaces/srv/SetParameters', 'rcl_interfaces/srv/SetParametersAtomically',
    'type_description_interfaces/srv/GetTypeDescription'})
_SRV_SPLIT = re.compile(r'^---[ \t]*\r?$\n?', re.MULTILINE)


class CallFailed(RuntimeError):
    """A node did not answer, or refused; ``str()`` says which and why."""


def foxglove_name(node: str, parameter: str) -> str:
    return f'{node}.{parameter}'


def split_name(name: str) -> tuple[str, str]:
    node, sep, parameter = name.partition('.')
    if not sep or not node.startswith('/') or not parameter:
        raise CallFailed(f'{name!r} is no parameter name (NODE.PARAMETER, e.g. '
                         f'/demo/agent_node.mode)')
    return node, parameter


def to_foxglove(name: str, value: ParameterValue) -> foxglove.Parameter:
    """A ROS parameter value as the protocol's (doubles typed float64, bytes byte_array)."""
    plain = parameter_value_to_python(value)
    if hasattr(plain, 'tolist'):
        plain = plain.tolist()
    elif isinstance(plain, (list, tuple)):
        plain = list(plain)
    kind = {ParameterType.PARAMETER_DOUBLE: foxglove.ParameterType.Float64,
            ParameterType.PARAMETER_DOUBLE_ARRAY: foxglove.ParameterType.Float64Array,
            ParameterType.PARAMETER_BYTE_ARRAY: foxglove.ParameterType.ByteArray}.get(value.type)
    if kind == foxglove.ParameterType.ByteArray:
        plain = bytes(plain)
    return foxglove.Parameter(name, value=plain, type=kind)


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _is_integral(v) -> bool:
    return _is_number(v) and float(v).is_integer()


# Declared type -> (the ParameterValue field, whether a protocol value fits, its conversion).
_SCALARS = {
    ParameterType.PARAMETER_BOOL: ('bool_value', lambda v: isinstance(v, bool), bool),
    ParameterType.PARAMETER_INTEGER: ('integer_value', _is_integral, int),
    ParameterType.PARAMETER_DOUBLE: ('double_value', _is_number, float),
    ParameterType.PARAMETER_STRING: ('string_value', lambda v: isinstance(v, str), str),
}
_ARRAYS = {
    ParameterType.PARAMETER_BOOL_ARRAY: ('bool_array_value', ParameterType.PARAMETER_BOOL),
    ParameterType.PARAMETER_INTEGER_ARRAY: ('integer_array_value',
                                            ParameterType.PARAMETER_INTEGER),
    ParameterType.PARAMETER_DOUBLE_ARRAY: ('double_array_value', ParameterType.PARAMETER_DOUBLE),
    ParameterType.PARAMETER_STRING_ARRAY: ('string_array_value', ParameterType.PARAMETER_STRING),
}


def to_ros(value, declared: int) -> ParameterValue:
    """A protocol value as a ROS value of the parameter's declared type; CallFailed if it is
    not one (the node would refuse a change of type)."""
    out = ParameterValue(type=declared)
    refused = CallFailed(f'{value!r} is not a value of the parameter\'s type')
    if declared in _SCALARS:
        field, fits, convert = _SCALARS[declared]
        if not fits(value):
            raise refused
        setattr(out, field, convert(value))
    elif declared in _ARRAYS:
        field, element = _ARRAYS[declared]
        _, fits, convert = _SCALARS[element]
        if not isinstance(value, list) or not all(fits(v) for v in value):
            raise refused
        setattr(out, field, [convert(v) for v in value])
    elif declared == ParameterType.PARAMETER_BYTE_ARRAY and isinstance(value, (str, bytes)):
        try:
            raw = base64.b64decode(value, validate=True) if isinstance(value, str) else value
        except ValueError:
            raise refused from None
        out.byte_array_value = [bytes([b]) for b in raw]
    else:
        raise refused
    return out


def service_definitions(type_name: str, messages) -> tuple[str, str]:
    """The full ``ros2msg`` texts of a service's request and response, as the ``.msg`` ones
    (``messages``: a :class:`rl_runtime.msgdefs.DefinitionSource`)."""
    package, _, name = type_name.partition('/srv/')
    share = share_directory(package)
    path = None if share is None else share / 'srv' / f'{name}.srv'
    if path is None or not path.is_file():
        raise CallFailed(f'no definition of {type_name} installed')
    parts = _SRV_SPLIT.split(path.read_bytes().decode('utf-8'), maxsplit=1)
    if len(parts) != 2:
        raise CallFailed(f'{path} has no "---" line')
    texts = []
    for part in parts:
        for dep in msg_dependencies(part, package):
            part += '\n' + SEPARATOR + f'MSG: {dep}\n' + messages.get(dep).text
        texts.append(part)
    return texts[0], texts[1]


def wait(future, timeout: float, what: str):
    """The future's result, completed by the node's executor on another thread. Polled: a
    done-callback would run as a task of the executor, which the node's spin loop
    (rl_runtime.hot_path) does not wake for."""
    end = time.monotonic() + timeout
    while not future.done():
        if time.monotonic() > end:
            future.cancel()
            raise CallFailed(f'{what}: no answer within {timeout:g} s')
        time.sleep(POLL)
    if future.exception() is not None:
        raise CallFailed(f'{what}: {future.exception()}')
    return future.result()


@dataclass
class AdvertisedService:
    name: str
    type_name: str
    client: object              # rclpy Client
    calls: int = 0
    failures: int = 0


class ParameterAccess:
    """Get and set the parameters of the nodes of a namespace through their services (and of
    no other node)."""

    def __init__(self, node, nodes_of_namespace, timeout: float):
        self.node = node
        self.nodes_of_namespace = nodes_of_namespace   # () -> full node names
        self.timeout = timeout
        self.clients: dict[str, AsyncParameterClient] = {}
        self.lock = threading.Lock()

    def client(self, full_name: str) -> AsyncParameterClient:
        if full_name not in self.nodes_of_namespace():
            raise CallFailed(f'{full_name} is not a node of the bridge\'s namespace')
        with self.lock:
            if full_name not in self.clients:
                self.clients[full_name] = AsyncParameterClient(self.node, full_name)
            client = self.clients[full_name]
        # A new client matches the node's services after a moment (discovery).
        if not client.wait_for_services(timeout_sec=self.timeout):
            raise CallFailed(f'{full_name} has no parameter services')
        return client

    def get(self, names: list[str]) -> list[foxglove.Parameter]:
        """The named parameters (all of every node of the namespace when ``names`` is empty);
        a node that does not answer is left out."""
        wanted: dict[str, list[str]] = {}
        if names:
            for name in names:
                node, parameter = split_name(name)
                wanted.setdefault(node, []).append(parameter)
        else:
            wanted = {node: [] for node in self.nodes_of_namespace()}
        out = []
        for node, parameters in wanted.items():
            try:
                out += [to_foxglove(foxglove_name(node, n), v)
                        for n, v in self.values(node, parameters)]
            except CallFailed:
                continue
        return out

    def values(self, node: str, parameters: list[str]) -> list[tuple[str, ParameterValue]]:
        client = self.client(node)
        if not parameters:
            listed = wait(client.list_parameters([], 0), self.timeout, f'{node} list')
            parameters = sorted(listed.result.names)
        got = wait(client.get_parameters(parameters), self.timeout, f'{node} get')
        return [(n, v) for n, v in zip(parameters, got.values)
                if v.type != ParameterType.PARAMETER_NOT_SET]

    def set(self, parameters: list[foxglove.Parameter]) -> tuple[list[str], list[str]]:
        """Sets each on its node; returns the names set and the refusals (one line each)."""
        by_node: dict[str, list[foxglove.Parameter]] = {}
        refusals = []
        for p in parameters:
            try:
                by_node.setdefault(split_name(p.name)[0], []).append(p)
            except CallFailed as exc:
                refusals.append(str(exc))
        done = []
        for node, group in by_node.items():
            try:
                client = self.client(node)
                names = [split_name(p.name)[1] for p in group]
                current = wait(client.get_parameters(names), self.timeout, f'{node} get')
                messages = []
                for p, name, value in zip(group, names, current.values):
                    if value.type == ParameterType.PARAMETER_NOT_SET:
                        refusals.append(f'{p.name}: no such parameter')
                    elif p.get_value() is None:
                        refusals.append(f'{p.name}: a declared parameter cannot be unset')
                    else:
                        try:
                            messages.append(ParameterMsg(name=name, value=to_ros(
                                p.get_value(), value.type)))
                        except CallFailed as exc:
                            refusals.append(f'{p.name}: {exc}')
                if not messages:
                    continue
                results = wait(client.set_parameters(messages), self.timeout, f'{node} set')
                for message, result in zip(messages, results.results):
                    name = foxglove_name(node, message.name)
                    if result.successful:
                        done.append(name)
                    else:
                        refusals.append(f'{name}: {result.reason or "refused"}')
            except CallFailed as exc:
                refusals += [f'{p.name}: {exc}' for p in group]
        return done, refusals


def service_call(service: AdvertisedService, payload: bytes, timeout: float) -> bytes:
    """One call: the CDR request in, the CDR response out (CallFailed names the failure)."""
    srv = import_message_type(service.type_name)
    try:
        request = deserialize_message(payload, srv.Request)
    except Exception as exc:   # noqa: BLE001 - any undecodable payload is the client's error
        raise CallFailed(f'{service.name}: the request is not a CDR {service.type_name} '
                         f'request ({type(exc).__name__})') from None
    if not service.client.service_is_ready():
        raise CallFailed(f'{service.name}: no server')
    response = wait(service.client.call_async(request), timeout, service.name)
    return serialize_message(response)
