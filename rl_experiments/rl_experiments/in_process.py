"""A run of the env node and the agent node's lock-step loop in one process, without ROS.

The same vector env, the same env server, the same algorithm, the same agent server and the
same seeds as the two nodes (``rl_core.rollout`` hands the outputs over instead of
publishing), so a run here is the run through the nodes, step for step, only faster: what
lets the experiments cover many seeds, and what their tests check against real node
processes.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from rl_agent_node.agent_server import AgentCore, StreamServer
from rl_agent_node.algorithms import ALGORITHMS, build_algorithm, env_spec
from rl_agent_node.convergence import make_rule
from rl_agent_node.finite_horizon import greedy_value
from rl_core import rollout
from rl_core.goals import success_rule
from rl_env_node.env_server import EnvServer, default_lanes
from rl_env_node.envs.registry import ENVIRONMENTS, entry_for

# Any ids do in one process; they only have to agree between the two sides.
RUN_ID, AGENT_ID = 1, 1


@dataclass
class RunResult:
    returns: list = field(default_factory=list)       # per episode, in the order they ended
    lengths: list = field(default_factory=list)
    evaluation: list = field(default_factory=list)    # per episode: greedy (no learning)?
    env_index: list = field(default_factory=list)
    episode_id: list = field(default_factory=list)
    checkpoints: list = field(default_factory=list)   # (training episodes, exact greedy value)
    q_snapshots: list = field(default_factory=list)   # the Q-table at each checkpoint
    batch_steps: int = 0
    env_steps: int = 0
    algo: object = None
    algo_core: object = None    # the agent's AgentCore (mode, stopping rule, kept policy)
    env: object = None


def env_id_of(env_config) -> str:
    """The id of the env of our own whose config this is (any other env names its id)."""
    return next(name for name, e in ENVIRONMENTS.items() if isinstance(env_config, e.config_cls))


def make_servers(env_config, env_seed: int, algorithm: str, algo_config, agent_seed: int,
                 num_envs: int = 1, env_id: str | None = None, train_episodes: int = 0,
                 q_table_every: int = 0, stats_window: int = 100, stop_config=None,
                 lanes: int = 0, solved_return: float | None = None):
    """(env server, agent stream server) as an env node and an agent node would build them
    (``stop_config``: the agent's stopping rule parameters, a ConvergenceConfig; ``lanes``:
    the env node's parameter, 0 for its default; ``env_id`` any id the env node serves, with
    its config, e.g. ``CartPole-v1`` with a GymConfig; ``solved_return``: the agent's, with
    train_until_solved)."""
    env_id = env_id or env_id_of(env_config)
    entry = entry_for(env_id)
    vector_env = entry.make_vector(env_config, num_envs)
    info_fields = None
    if entry.info_topic:
        from rl_msgs_py import contract   # the field names are the contract's
        info_fields = contract.STEP_INFO_FIELDS[entry.info_topic]
    env = EnvServer(vector_env, env_seed, RUN_ID, info_fields,
                    lanes=lanes or default_lanes(num_envs))
    description = dict(entry.describe(env_config, vector_env), num_envs=num_envs)
    model = entry.model(vector_env) if entry.model is not None else None
    algo = build_algorithm(algorithm, algo_config, description, agent_seed, num_envs,
                           model if ALGORITHMS[algorithm].needs_model else None)
    rule = evaluate = None
    if stop_config is not None:
        rule, evaluate = make_rule(stop_config, model, env_config.max_episode_steps,
                                   train_episodes)
    core = AgentCore(algo, stats_window, train_episodes, q_table_every, rule=rule,
                     evaluate=evaluate, solved_return=solved_return,
                     success_rule=success_rule(description))
    spec = env_spec(algorithm, description, algo_config)
    agent = StreamServer(core, num_envs, 0, RUN_ID, AGENT_ID, spec.n_states,
                         spec.observation_size, spec.action_size)
    return env, agent


def run_in_process(env_config, env_seed: int, algorithm: str, algo_config, agent_seed: int,
                   train_episodes: int, eval_episodes: int = 0, checkpoint_every: int = 0,
                   num_envs: int = 1, on_stats=None, until=None,
                   stop_config=None, lanes: int = 0, env_id: str | None = None,
                   solved_return: float | None = None, stats_window: int = 100) -> RunResult:
    """Trains ``train_episodes`` episodes (the agent then switches itself to greedy
    evaluation, as its ``train_episodes`` parameter does; with ``stop_config`` its stopping
    rule, with ``solved_return`` the mean return, may end training sooner) and evaluates
    ``eval_episodes``.
    With ``checkpoint_every`` the exact greedy value is recorded every that many training
    episodes (a FrozenLake model is needed). ``until(result)``, asked after every batch of
    finished episodes, ends the run early when it says so."""
    env, agent = make_servers(env_config, env_seed, algorithm, algo_config, agent_seed,
                              num_envs, env_id, train_episodes=train_episodes,
                              stats_window=stats_window, stop_config=stop_config,
                              lanes=lanes, solved_return=solved_return)
    core = agent.core
    model = None
    if checkpoint_every:
        model = ENVIRONMENTS[env_id_of(env_config)].model(env.env)
    horizon = getattr(env_config, 'max_episode_steps', 0)
    result = RunResult(algo=core.algorithm, algo_core=core, env=env)
    evaluated = [0]

    def stats(rows: np.ndarray) -> None:
        result.env_index += rows[:, 0].astype(int).tolist()
        result.episode_id += rows[:, 1].astype(int).tolist()
        result.returns += rows[:, 2].tolist()
        result.lengths += rows[:, 3].astype(int).tolist()
        result.evaluation += rows[:, 5].astype(bool).tolist()
        evaluated[0] += int(rows[:, 5].sum())
        if checkpoint_every:
            done = core.train_episodes_done
            while (len(result.checkpoints) + 1) * checkpoint_every <= min(done, train_episodes):
                q = np.array(core.algorithm.table(), dtype=np.float64)
                result.q_snapshots.append(q)
                result.checkpoints.append(((len(result.checkpoints) + 1) * checkpoint_every,
                                           greedy_value(model, q, horizon)))
        if on_stats is not None:
            on_stats(rows)

    def finished() -> bool:
        trained = core.train_episodes_done >= train_episodes or (
            core.rule is not None and core.rule.decision.stop) or bool(core.solved_at)
        return (trained and evaluated[0] >= eval_episodes) \
            or (until is not None and until(result))

    try:
        result.batch_steps = rollout.run(env, agent, finished, stats)
    finally:
        env.env.close()
    result.env_steps = env.counters['steps']
    return result
