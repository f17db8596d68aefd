"""Every node's parameters for the run metadata, asked for without ever blocking the recorder.

Each new node of the namespace gets an ``rclpy.parameter_client.AsyncParameterClient``; every
discovery tick moves each query one step (list the names, then get each value, one request per
name: a parameter declared without a value makes rclpy answer a batch with nothing). A request
unanswered for RESEND_AFTER is sent again: a service may answer before its reply writer has
matched our client (discovery is asymmetric), and that reply is lost.
"""
from __future__ import annotations

import time

from rclpy.parameter import parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient

from rl_msgs_py import contract

QUERY_TIMEOUT = 30.0
RESEND_AFTER = 1.0


class _Query:

    def __init__(self, client: AsyncParameterClient, now: float):
        self.client = client
        self.since = now
        self.names: list[str] | None = None      # None until the list is answered
        self.requests: dict = {}                 # name (None: the list) -> (sent at, future)

    def send(self, now: float) -> None:
        wanted = [None] if self.names is None else self.names
        for key in wanted:
            sent = self.requests.get(key)
            if sent is None or (not sent[1].done() and now - sent[0] > RESEND_AFTER):
                future = (self.client.list_parameters() if key is None
                          else self.client.get_parameters([key]))
                self.requests[key] = (now, future)

    def collect(self) -> dict | None:
        """The parameters once every answer is in (advancing from list to get), else None."""
        if self.names is None:
            listed = self.requests.get(None)
            if listed is not None and listed[1].done() and listed[1].result() is not None:
                self.names = list(listed[1].result().result.names)
                self.requests = {}
            return {} if self.names == [] else None
        answers = [self.requests.get(n) for n in self.names]
        if not all(a is not None and a[1].done() for a in answers):
            return None
        values = {}
        for name, (_, future) in zip(self.names, answers):
            answer = future.result()
            values[name] = (parameter_value_to_python(answer.values[0])
                            if answer is not None and answer.values else None)
        return values


class ParameterHarvester:
    """Calls ``on_parameters(node name, {parameter: value})`` once per node ``in_scope``."""

    def __init__(self, node, in_scope, on_parameters):
        self.node = node
        self.in_scope = in_scope
        self.on_parameters = on_parameters
        self.done: set[str] = set()
        self.queries: dict[str, _Query] = {}

    def tick(self) -> None:
        me = self.node.get_fully_qualified_name()
        now = time.monotonic()
        for name, ns in self.node.get_node_names_and_namespaces():
            fqn = contract.qualified(ns, name)
            if fqn != me and fqn not in self.done and fqn not in self.queries \
                    and self.in_scope(fqn):
                # AsyncParameterClient has no destroy: its few clients live as long as the
                # recorder (a handful of nodes per run).
                self.queries[fqn] = _Query(AsyncParameterClient(self.node, fqn), now)
        for fqn, query in list(self.queries.items()):
            if now - query.since > QUERY_TIMEOUT:
                self.node.get_logger().warn(f'no parameters recorded for {fqn}: it did not '
                                            'answer')
                self._end(fqn)
                continue
            if not query.client.services_are_ready():
                continue
            query.send(now)
            values = query.collect()
            if values is not None:
                self.on_parameters(fqn, values)
                self._end(fqn)

    def _end(self, fqn: str) -> None:
        self.queries.pop(fqn)
        self.done.add(fqn)

