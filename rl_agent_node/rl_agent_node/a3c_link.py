"""The agent node's side of A3C: its ``a3c_worker`` algorithm's gradients go out on the
learner's ``a3c_gradients``, the learner's latched ``a3c_parameters`` come in.

A thin adapter: the worker (``a3c.ActorCriticWorker``) computes, this class only carries. The
parameters are taken in the subscription's callback, between two env messages: the env loop
never waits for them, and a worker always acts with the newest it has received. Until the
first parameters have arrived the agent does not follow its env (it has nothing to act with);
a worker started late gets the current ones, latched. A restarted learner (a new learner id,
or a version lower than the worker's) is followed from its first message on.
"""
from __future__ import annotations

from std_msgs.msg import Float64MultiArray

from rl_agent_node.actor_critic import flatten, parameter_count, unflatten
from rl_agent_node.algorithm import DescriptionError
from rl_msgs_py import a3c_codec, contract
from rl_msgs_py.codec import ContractError


class GradientLink:

    def __init__(self, node, learner_namespace: str):
        self.node = node
        namespace = node.resolve_namespace(learner_namespace)

        def topic(name):
            return name if namespace is None else contract.qualified(namespace, name)
        self.worker_id = node.agent_id
        self.algorithm = None
        self.latest: a3c_codec.ParametersMessage | None = None   # newest received
        self.learner_id: int | None = None                       # of the parameters in use
        self.counters = {'gradients_sent': 0, 'parameters_received': 0, 'parameters_version': -1,
                         'rejected_parameters': 0}
        self.gradient_topic = topic(contract.TOPIC_A3C_GRADIENTS)
        self.publisher = node.create_publisher(Float64MultiArray, self.gradient_topic,
                                               contract.STREAM_QOS)
        node.create_subscription(Float64MultiArray, topic(contract.TOPIC_A3C_PARAMETERS),
                                 self.on_parameters, contract.LATCHED_QOS)

    @property
    def ready(self) -> bool:
        """Whether the learner's parameters have arrived (the agent may follow its env)."""
        return self.latest is not None

    def attach(self, algorithm) -> None:
        """Hands the newest parameters to the worker just built; DescriptionError when the
        learner's network does not fit this env (the agent cannot serve it)."""
        size = parameter_count(algorithm.shapes)
        if self.latest.vector.size != size:
            raise DescriptionError(f'the learner\'s parameters have {self.latest.vector.size} '
                                   f'values, a network for this env '
                                   f'({algorithm.network.describe()}) has {size}: '
                                   'inputs / hidden_units / hidden_layers / use_bias / the env '
                                   'differ')
        self.algorithm = algorithm
        self._take(self.latest)

    def on_parameters(self, msg: Float64MultiArray) -> None:
        try:
            parameters = a3c_codec.decode_parameters(msg)
        except ContractError:
            self.counters['rejected_parameters'] += 1
            return
        self.counters['parameters_received'] += 1
        self.latest = parameters
        if self.algorithm is not None:
            self._take(parameters)

    def _take(self, parameters: a3c_codec.ParametersMessage) -> None:
        worker = self.algorithm
        restarted = parameters.learner_id != self.learner_id or \
            parameters.version < worker.version
        try:
            arrays = unflatten(parameters.vector, worker.shapes)
            taken = worker.set_parameters(arrays, parameters.version, force=restarted)
        except ValueError as exc:
            self.counters['rejected_parameters'] += 1
            self.node.get_logger().warn(f'learner parameters refused: {exc}',
                                        throttle_duration_sec=10.0)
            return
        if taken:
            if restarted and self.learner_id is not None:
                self.node.get_logger().info(f'learner restarted: following its version '
                                            f'{parameters.version}')
            self.learner_id = parameters.learner_id
            self.counters['parameters_version'] = worker.version

    def send(self) -> None:
        """Publishes the gradients the worker has computed since the last call."""
        if self.algorithm is None:
            return
        for gradient in self.algorithm.take_gradients():
            self.publisher.publish(a3c_codec.encode_gradient(
                gradient.version, gradient.transitions, self.worker_id,
                flatten(gradient.arrays)))
            self.counters['gradients_sent'] += 1
