"""A3C through node processes: one ``a3c_learner`` and W (env node, ``a3c_worker`` agent node)
pairs, laid out as ``ros2 run`` would start them, e.g. on several hosts.

    learner   <namespace>            (its a3c_gradients, a3c_parameters, diagnostics)
    worker w  <namespace>/w<w>       (env_node and agent_node, learner_namespace <namespace>)

What the demo, the study and the tests share: starting the nodes, and reading how far the
learner is from its checkpoint file or from its latched parameters (:class:`LearnerWatch`).
"""
from __future__ import annotations

import os

import numpy as np
from std_msgs.msg import Float64MultiArray

from rl_agent_node.a3c import ActorCriticLearner, ActorCriticWorker
from rl_agent_node.actor_critic import ActorCriticConfig, make_network, unflatten
from rl_core.checkpoint import CheckpointError
from rl_experiments.deep_in_process import evaluate
from rl_msgs_py import a3c_codec, contract
from rl_runtime.launching import Launch, NodeProcess

LEARNER_NODE = ('rl_agent_node', 'a3c_learner')
ENV_NODE = ('rl_env_node', 'env_node')
AGENT_NODE = ('rl_agent_node', 'agent_node')
LEARNER_STATUS = 'a3c_learner: gradients'


def worker_namespace(namespace: str, w: int) -> str:
    return contract.qualified(namespace, f'w{w}')


def start_learner(launch: Launch, namespace: str, parameters: dict | None = None,
                  prefix: tuple[str, ...] = ()) -> NodeProcess:
    return launch.node(*LEARNER_NODE, 'a3c_learner', namespace=namespace,
                       parameters=parameters, prefix=prefix)


def worker_parameters(namespace: str, w: int, seed: int, extra: dict | None = None) -> dict:
    """The agent node's parameters of worker ``w``: seed ``seed + w``, the learner's
    namespace."""
    return {'algorithm': 'a3c_worker', 'seed': seed + w, 'learner_namespace': namespace,
            **(extra or {})}


def start_worker(launch: Launch, namespace: str, w: int, seed: int,
                 agent_parameters: dict | None = None, env_parameters: dict | None = None,
                 prefix: tuple[str, ...] = ()) -> tuple[NodeProcess, NodeProcess]:
    """Worker ``w``'s env node (seed ``seed + 1000 w``, ``start: auto``) and agent node."""
    ns = worker_namespace(namespace, w)
    env = launch.node(*ENV_NODE, f'env_w{w}', namespace=ns, prefix=prefix,
                      parameters={'seed': seed + 1000 * w, **(env_parameters or {})})
    agent = launch.node(*AGENT_NODE, f'worker_w{w}', namespace=ns, prefix=prefix,
                        parameters=worker_parameters(namespace, w, seed, agent_parameters))
    return env, agent


def read_learner(path: str, config: ActorCriticConfig = ActorCriticConfig(),
                 n_states: int = 16, n_actions: int = 4) -> ActorCriticLearner | None:
    """The learner saved at ``path``, or None while there is none (yet)."""
    if not os.path.exists(path):
        return None
    learner = ActorCriticLearner(config, n_states, n_actions, 0)
    try:
        learner.load(path)
    except CheckpointError:
        return None
    return learner


def policy_return(config: ActorCriticConfig, params, n_inputs: int, n_actions: int,
                  env_id: str, episodes: int, seed: int = 1000, explore: bool = False) -> float:
    """The mean return of the greedy policy (argmax pi; ``explore``: pi itself, sampled from
    a generator of ``seed``) of the vector-input ``params`` over ``episodes`` episodes of
    ``env_id`` in one process, seeds ``seed``, ``seed + 1``, ..."""
    worker = ActorCriticWorker(config, n_inputs, n_actions, seed)
    worker.set_parameters(params, 0)
    return float(np.mean(evaluate(worker, env_id, episodes, seed, explore)))


class LearnerWatch:
    """Follows the learner's latched parameters (and its diagnostics) through a monitor node
    (``rl_runtime.monitor.RunMonitor`` of the learner's namespace)."""

    def __init__(self, monitor, config: ActorCriticConfig = ActorCriticConfig(),
                 n_states: int = 16, n_actions: int = 4):
        self.monitor = monitor
        self.network = make_network(config, n_states, n_actions)
        self.shapes = self.network.shapes
        self.n_states = n_states
        self.params = None
        self.version = -1
        self.received = 0
        monitor.create_subscription(Float64MultiArray, contract.TOPIC_A3C_PARAMETERS,
                                    self._on_parameters, contract.LATCHED_QOS)

    def _on_parameters(self, msg) -> None:
        message = a3c_codec.decode_parameters(msg)
        self.params = unflatten(message.vector, self.shapes)
        self.version = message.version
        self.received += 1

    def policy(self) -> np.ndarray:
        """pi of every state (one-hot inputs)."""
        return self.network.policy_and_values(self.params, np.arange(self.n_states))[0]

    def values(self) -> np.ndarray:
        return self.network.policy_and_values(self.params, np.arange(self.n_states))[1]

    def greedy_policy(self) -> np.ndarray:
        return self.policy().argmax(axis=1)

    def status(self) -> dict:
        return self.monitor.status(LEARNER_STATUS)
