"""A real lock-step run in one process (the env and agent servers the nodes wrap), written to a
bag as the recorder would see it: every state, reward and action message, the env's description
and model, the agent's statistics and Q-table snapshots; optionally with republished messages."""
from __future__ import annotations

import numpy as np

from bag_fixtures import RunBag
from rl_agent_node.algorithms import ALGORITHMS
from rl_env_node.envs.frozen_lake import FrozenLakeConfig, describe, tabular_model
from rl_experiments.in_process import RUN_ID, make_servers
from rl_msgs_py import codec, model_codec

AGENT = {'algorithm': 'q_learning', 'seed': 3, 'learning_rate': 0.2, 'discount': 0.99,
         'epsilon': 1.0, 'epsilon_decay': 0.98, 'epsilon_min': 0.05, 'train_episodes': 150}
ENV = {'env_id': 'FrozenLake-v1', 'seed': 1, 'num_envs': 1, 'map_name': '4x4',
       'is_slippery': True, 'max_episode_steps': 100, 'start': 'on_reset'}


def recorded_run(path, train=150, evaluations=30, republish_every=0, num_envs=1,
                 agent=None, env=None, run=None, until_episodes=None, parameters=True,
                 lose_every=0):
    """Runs ``train`` training episodes, then ``evaluations`` greedy ones, recording it all to
    ``path``; every ``republish_every``-th step the env's output and the agent's answer go out
    twice (a republish and the answer to it). ``run`` is the run record (git commit, ...);
    ``until_episodes`` stops after that many episodes instead; without ``parameters`` the
    nodes' parameters are left out; every ``lose_every``-th state message is lost (numbered
    but not written, as a starved recorder loses it). Returns the agent stream server."""
    agent_params = dict(AGENT, train_episodes=train, **(agent or {}))
    env_params = dict(ENV, num_envs=num_envs, **(env or {}))
    config = FrozenLakeConfig(map_name=env_params['map_name'],
                              is_slippery=env_params['is_slippery'],
                              max_episode_steps=env_params['max_episode_steps'])
    config_cls = ALGORITHMS[agent_params['algorithm']].config_cls
    algo_config = config_cls(**{k: v for k, v in agent_params.items()
                                if k in config_cls.__dataclass_fields__})
    env_server, agent_server = make_servers(config, env_params['seed'],
                                            agent_params['algorithm'], algo_config,
                                            agent_params['seed'], num_envs,
                                            train_episodes=train, q_table_every=50)
    bag = RunBag(path)
    if run is not None:
        bag.writer.add_metadata('rl_bag.run', run)
    if parameters:
        bag.parameters('env_node', env_params)
        bag.parameters('agent_node', agent_params)
    description = dict(describe(config, _single(config)), run_id=RUN_ID, num_envs=num_envs,
                       seed=env_params['seed'])
    bag.publish('description', codec.encode_description(description))
    bag.publish('model', model_codec.encode_model(tabular_model(_single(config))))
    core = agent_server.core
    (output,), step = env_server.start(), 0
    while True:
        copies = 2 if republish_every and step % republish_every == republish_every - 1 else 1
        for _ in range(copies):
            if output.reward is not None:
                bag.publish('reward', codec.encode_reward(output.reward))
            if lose_every and step % lose_every == lose_every - 1:
                bag.sequence[f'{bag.ns}/state'] += 1
            else:
                bag.publish('state', codec.encode_state(output.state))
        answers = agent_server.on_reward(output.reward) if output.reward is not None else []
        answers += agent_server.on_state(output.state)
        actions = None
        for answer, stats in answers:
            if stats is not None:
                bag.publish('episode_stats', codec.encode_episode_stats([
                    dict(zip(('env_index', 'episode_id', 'return', 'length', 'success_rate',
                              'evaluation', 'epsilon'), row)) for row in stats.tolist()]))
            if core.snapshot_due:
                core.snapshot_due = False
                bag.publish('q_table', codec.encode_q_table(core.algorithm.table()))
            actions = answer if answer is not None else actions
        step += 1
        evals = core.episodes_done - core.train_episodes_done
        done = core.episodes_done >= until_episodes if until_episodes is not None else \
            evals >= evaluations
        if done or actions is None:
            break
        for _ in range(copies):
            bag.publish('action', codec.encode_action(actions))
        output, = env_server.on_action(actions)
    bag.close()
    return agent_server


def _single(config):
    from rl_env_node.envs.frozen_lake import make_frozen_lake
    return make_frozen_lake(config)


def online_q(agent_server) -> np.ndarray:
    return agent_server.core.algorithm.q.copy()
