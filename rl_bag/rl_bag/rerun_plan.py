"""What a rerun of a recorded run starts, and whether it may: read from the bag alone.

The recorder stores every node's parameters, the git commit of the sources and the env's
description in MCAP metadata records (:mod:`rl_bag.run_info`). A rerun starts an env node and an
agent node with those parameters (seeds included) in a namespace of its own, and is refused
when it would not run the same code or speak the same contract: another git commit whose
sources differ (recordings and docs aside), or another contract version. Parameters that would
touch files of the recorded run (``save_path`` and its checkpoints) are switched off. The nodes
refuse parameters they do not declare, so a recorded parameter this build's node no longer has
is left out and one added since the recording takes its default, each named in a note (the
parameter names a node declares come from the caller: pure, no rclpy).
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Callable

from rl_bag.recorded_stream import REWARD, STATE, RecordedStream
from rl_bag.run_data import node_with, parameters_of
from rl_bag.run_info import RUN_RECORD, git_state, sources_differ
from rl_msgs_py import contract

# Agent parameters a rerun sets: it must never write over the recorded run's checkpoint.
NO_CHECKPOINTS = {'save_path': '', 'resume': False, 'checkpoint_every': 0,
                  'checkpoint_period': 0.0}


# Declared by rclpy in every node, whatever the node's own parameters.
ROS_PARAMETERS = frozenset({'use_sim_time', 'start_type_description_service'})

# (node kind 'env' or 'agent', its recorded parameters) -> the names this build's node
# declares with them.
DeclaredParameters = Callable[[str, dict], set]


class CannotRerun(ValueError):
    """The bag lacks what a rerun needs (no --force helps)."""


@dataclass
class RerunPlan:
    namespace: str                       # the recorded run's
    env_node: str
    env_parameters: dict
    agent_node: str
    agent_parameters: dict
    targets: dict[int, int]              # env index -> last recorded episode id
    refusals: list[str] = field(default_factory=list)   # --force overrides them
    notes: list[str] = field(default_factory=list)
    checks: list[str] = field(default_factory=list)     # what was checked and found equal

    @property
    def train_episodes(self) -> int:
        return int(self.agent_parameters.get('train_episodes') or 0)


def _short(commit: str) -> str:
    return commit[:12] if commit else 'none'


def check_commit(recorded: dict, current: dict, git_dir: str | None) -> tuple[str | None, str]:
    """(a refusal or None, what was found) for the recorded and the current git state."""
    was, now = recorded.get('git_commit', ''), current.get('git_commit', '')
    if not was:
        return 'the bag names no git commit (recorded outside a git work tree)', ''
    if not now:
        return (f'the bag was recorded at git commit {_short(was)}; here is no git work tree '
                f'to compare with (--git-dir)'), ''
    if was == now:
        return None, f'git commit {_short(now)}: the same'
    differ = sources_differ(was, now, git_dir)
    if differ is None:
        return (f'the bag was recorded at git commit {_short(was)}, which this repository '
                f'does not have (here: {_short(now)})'), ''
    if differ:
        return (f'the bag was recorded at git commit {_short(was)}, this work tree is at '
                f'{_short(now)}, and sources differ between them'), ''
    return None, (f'git commit {_short(now)}, recorded at {_short(was)}: no source file '
                  f'differs between them (only bags or docs)')


def external_resets(stream: RecordedStream) -> int:
    """Episodes of the first env run that ended without a terminal or truncated reward (a
    ``reset`` from outside, which a rerun does not repeat)."""
    if not stream.run_ids:
        return 0
    run = stream.run_ids[0]
    states = stream.state.of_run(run).keys
    rewards = stream.reward.of_run(run)
    ended = {(i, e) for (_, i, e, _), v in zip(rewards.keys.tolist(), rewards.values.tolist())
             if v[1] or v[2]}
    started = {(i, e) for _, i, e, k in states.tolist() if k == 0}
    return sum(1 for i, e in started if (i, e - 1) in started and (i, e - 1) not in ended)


def fit_parameters(kind: str, node: str, parameters: dict, recorded: set, declared: set,
                   notes: list[str]) -> dict:
    """Those of ``parameters`` that ``declared`` (this build's node) holds; a note on the
    ``recorded`` names left out and on those the recording lacks (the node's defaults apply).
    ``recorded`` also names the parameters recorded unset (an empty array)."""
    declared = set(declared) | ROS_PARAMETERS
    kept = {k: v for k, v in parameters.items() if k in declared}
    dropped = sorted(set(recorded) - declared)
    added = sorted(declared - set(recorded) - ROS_PARAMETERS)
    if dropped:
        notes.append(f'{node} was recorded with parameters this build\'s {kind} node does not '
                     f'declare, left out: {", ".join(dropped)}')
    if added:
        notes.append(f'the recording predates {kind} parameters {", ".join(added)}: the rerun '
                     f'takes their defaults')
    return kept


def plan_rerun(stream: RecordedStream, git_dir: str | None = None,
               namespace: str = '/rerun',
               declared: DeclaredParameters | None = None) -> RerunPlan:
    """``declared``: the parameter names this build's nodes declare (None: every recorded
    parameter is passed on)."""
    params = parameters_of(stream.metadata)
    env = node_with(params, stream.namespace, 'env_id', 'env_node')
    agent = node_with(params, stream.namespace, 'algorithm', 'agent_node')
    if env is None or agent is None:
        missing = ' and '.join(n for n, x in (('env node', env), ('agent node', agent))
                               if x is None)
        raise CannotRerun(f'{stream.path}: no parameters of the {missing} of {stream.namespace} '
                          f'in the bag (the recorder asks every node of its namespace for them '
                          f'while the run goes on: was the run too short?)')
    env_parameters = {k: v for k, v in env[1].items() if v is not None}
    agent_parameters = {k: v for k, v in agent[1].items() if v is not None}
    agent_parameters.update({k: v for k, v in NO_CHECKPOINTS.items() if k in agent_parameters})
    recorded_ns = stream.namespace.rstrip('/')
    if agent_parameters.get('env_namespaces'):
        # Absolute names of the recorded run's namespace move along with the run.
        agent_parameters['env_namespaces'] = [
            namespace.rstrip('/') + n[len(recorded_ns):] if n.startswith(recorded_ns + '/')
            else n for n in agent_parameters['env_namespaces']]
    run_ids = stream.run_ids[:1]
    targets: dict[int, int] = {}
    for _, i, e, _ in (stream.state.of_run(run_ids[0]).keys.tolist() if run_ids else []):
        targets[i] = max(targets.get(i, -1), e)
    plan = RerunPlan(stream.namespace, env[0], env_parameters, agent[0], agent_parameters,
                     targets)
    run_record = next((d for n, d in stream.metadata if n == RUN_RECORD), {})
    refusal, found = check_commit(run_record, git_state(git_dir), git_dir)
    (plan.refusals if refusal else plan.checks).append(refusal or found)
    if run_record.get('git_dirty') == 'true':
        plan.notes.append('the recorded work tree had uncommitted changes: its commit does not '
                          'pin its sources')
    if git_state(git_dir).get('git_dirty') == 'true':
        plan.notes.append('this work tree has uncommitted changes: the sources run now are '
                          'not exactly its commit')
    version = stream.description.get('contract_version')
    if version not in contract.READABLE_VERSIONS:
        plan.refusals.append(f'the run was recorded under contract version {version}, these '
                             f'nodes read versions {contract.READABLE_VERSIONS_TEXT}')
    else:
        plan.checks.append(f'contract version {version}: the same')
    load_path = agent_parameters.get('load_path')
    if load_path and not os.path.exists(load_path):
        plan.refusals.append(f'the agent started from {load_path}, which is not there any '
                             f'more (with --force it starts fresh)')
        agent_parameters['load_path'] = ''
    if declared is not None:
        plan.env_parameters = fit_parameters('env', env[0], env_parameters, set(env[1]),
                                             declared('env', env_parameters), plan.notes)
        plan.agent_parameters = fit_parameters('agent', agent[0], agent_parameters,
                                               set(agent[1]), declared('agent', agent_parameters),
                                               plan.notes)
    if len(stream.run_ids) > 1:
        plan.notes.append(f'the bag holds {len(stream.run_ids)} env runs (a restarted env): '
                          f'only the first is rerun and compared')
    if not plan.train_episodes and plan.agent_parameters.get('stop_rule', 'none') == 'none':
        plan.notes.append('the recorded agent had train_episodes 0: if its training was ended '
                          'from outside (a mode switch), the rerun does not repeat that, and '
                          'the streams part there')
    resets = external_resets(stream)
    if resets:
        plan.notes.append(f'{resets} recorded episode(s) were cut short by a reset from '
                          f'outside, which the rerun does not repeat: the streams part there')
    if not targets or not len(stream.reward):
        raise CannotRerun(f'{stream.path}: no {STATE} and {REWARD} rows of the env run to '
                          f'compare a rerun with')
    return plan
