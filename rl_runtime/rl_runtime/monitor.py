"""A node that watches and steers a run from outside: what the demo and the tests use.

It listens to the agent's episode statistics and Q-table, the env's description and both nodes'
diagnostics, and it can switch the agent's mode (its ``set_parameters`` service) and restart the
env's episodes (its ``reset`` service), exactly as ``ros2 param set`` / ``ros2 service call``.
"""
from __future__ import annotations

import time

from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.srv import SetParameters
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import Float64MultiArray, String
from std_srvs.srv import Trigger

from rl_msgs_py import codec, contract
from rl_runtime.hot_path import Spinner, create_hot_subscription


class RunMonitor(Node):

    def __init__(self, namespace: str = '/', agent_node: str = 'agent_node',
                 env_node: str = 'env_node', name: str = 'run_monitor'):
        super().__init__(name, namespace=namespace)
        self.episodes: list[dict] = []
        self.q_table = None
        self.q_tables_received = 0
        self.q_tables: list = []          # every snapshot received, in order
        self.description = None
        self.diagnostics: dict[str, dict[str, int]] = {}
        self.rejected = 0                 # messages that did not decode (see _on_stats)
        ns = self.get_namespace()
        # The statistics come at the rate episodes end (thousands a second with many envs):
        # taken as bytes on the hot path, all that waits at each wake-up.
        create_hot_subscription(self, Float64MultiArray, contract.TOPIC_EPISODE_STATS,
                                self._on_stats, contract.STATS_QOS)
        self.create_subscription(Float64MultiArray, contract.TOPIC_Q_TABLE,
                                 self._on_q_table, contract.SNAPSHOT_QOS)
        self.create_subscription(String, contract.TOPIC_DESCRIPTION,
                                 self._on_description, contract.LATCHED_QOS)
        self.create_subscription(DiagnosticArray, contract.TOPIC_DIAGNOSTICS,
                                 self._on_diagnostics, contract.MONITOR_QOS)
        self.executor_ = SingleThreadedExecutor(context=self.context)
        self.executor_.add_node(self)
        self.spinner = None                # made at the first spin (subscriptions may follow)
        self.subscription_count = 0
        self.agent_params = self.create_client(
            SetParameters, contract.qualified(contract.qualified(ns, agent_node), 'set_parameters'))
        self.env_reset = self.create_client(Trigger, contract.qualified(ns, contract.SERVICE_RESET))

    # Anybody on the domain can publish on these topics (a replayed bag, a rogue): a message
    # that does not decode is counted in ``rejected`` and ignored, never raised.

    def _on_stats(self, msg):
        try:
            self.episodes.extend(codec.decode_episode_stats(msg))
        except ValueError:
            self.rejected += 1

    def _on_q_table(self, msg):
        try:
            q_table = codec.decode_q_table(msg)
        except ValueError:
            self.rejected += 1
            return
        self.q_table = q_table
        self.q_tables.append(q_table)
        self.q_tables_received += 1

    def _on_description(self, msg):
        try:
            self.description = codec.decode_description(msg)
        except ValueError:
            self.rejected += 1

    def _on_diagnostics(self, msg):
        self.diagnostics.update(codec.decode_diagnostics(msg))

    # --- queries ----------------------------------------------------------------------------

    def training_episodes(self) -> list[dict]:
        return [e for e in self.episodes if not e['evaluation']]

    def evaluation_episodes(self) -> list[dict]:
        return [e for e in self.episodes if e['evaluation']]

    def status(self, status_suffix: str) -> dict[str, int]:
        """The latest diagnostics values of the status whose name ends with the suffix
        (e.g. ``'env_node: action input'``), or {}."""
        for name, values in self.diagnostics.items():
            if name.endswith(status_suffix):
                return values
        return {}

    def counter(self, status_suffix: str, key: str) -> int:
        """A diagnostics counter of the status whose name ends with ``status_suffix``."""
        return self.status(status_suffix).get(key, 0)

    # --- steering ---------------------------------------------------------------------------

    def spin_until(self, predicate, timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if predicate():
                return True
            self.spin_once(min(0.05, max(deadline - time.monotonic(), 0.0)))
        return bool(predicate())

    def destroy_node(self):
        self.executor_.remove_node(self)
        self.executor_.shutdown(timeout_sec=0)
        return super().destroy_node()

    def spin_once(self, timeout: float = 0.05) -> None:
        if self.spinner is None or len(list(self.subscriptions)) != self.subscription_count:
            self.spinner = Spinner(self, self.executor_)
            self.subscription_count = len(list(self.subscriptions))
        self.spinner.spin_once(int(timeout * 1e9))

    def _call(self, client, request, timeout: float):
        if not client.wait_for_service(timeout_sec=timeout):
            raise TimeoutError(f'service {client.srv_name} not available')
        future = client.call_async(request)
        self.spin_until(future.done, timeout)
        if not future.done():
            raise TimeoutError(f'service {client.srv_name} did not answer')
        return future.result()

    def set_agent_parameters(self, timeout: float = 10.0, **values) -> None:
        request = SetParameters.Request(
            parameters=[Parameter(k, value=v).to_parameter_msg() for k, v in values.items()])
        for result in self._call(self.agent_params, request, timeout).results:
            if not result.successful:
                raise RuntimeError(f'agent refused {values}: {result.reason}')

    def reset_env(self, timeout: float = 10.0) -> str:
        response = self._call(self.env_reset, Trigger.Request(), timeout)
        if not response.success:
            raise RuntimeError(f'env reset failed: {response.message}')
        return response.message
