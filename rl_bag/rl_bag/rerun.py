"""Running a recorded run again (``ros2 bag rerun``): the plan from the bag, the run, and the
two recordings compared row by row (is the rerun's transition stream the recorded one?).

Rows are compared by their ids ``(env_index, episode_id, step_id)`` on each of ``state``,
``reward`` and ``action``, each row once (a republished state and its reward, and the answer
given again, are the same rows); the run ids (random per env process) and the message counters
are not compared. The rerun is compared up to where the recording ends, per topic and env: it
may run on a little longer. Differences are ordered by episode, step and topic (a step's reward
and state come before the action that answers it), so the first is where the runs part.
"""
from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from rl_bag.launch import Recording
from rl_bag.metadata import RUN_RECORD, git_state, sources_differ
from rl_bag.offline import ACTION, REWARD, RecordedStream, Rows, STATE, STREAM_TOPICS, VALUE_FIELDS
from rl_bag.reader import BagError
from rl_bag.run_data import node_with, parameters_of
from rl_msgs_py import contract


_RANK = {REWARD: 0, STATE: 1, ACTION: 2}


@dataclass(frozen=True)
class Difference:
    topic: str
    env_index: int
    episode_id: int
    step_id: int
    recorded: tuple | None     # the row's values (None: not in the recording)
    rerun: tuple | None        # (None: not in the rerun)

    def order(self) -> tuple:
        return (self.episode_id, self.step_id, _RANK[self.topic], self.env_index)

    def text(self) -> str:
        names = VALUE_FIELDS[self.topic]
        width = len(self.recorded or self.rerun or ())
        if width > len(names):    # a vector observation: observation_0 ..
            names = tuple(f'{names[0]}_{j}' for j in range(width))

        def values(v):
            if v is None:
                return 'no row'
            return ', '.join(f'{n} {_number(x)}' for n, x in zip(names, v))
        return (f'env {self.env_index}, episode {self.episode_id}, step {self.step_id}: '
                f'{self.topic} recorded {values(self.recorded)}, rerun {values(self.rerun)}')


def _number(x: float) -> str:
    return str(int(x)) if float(x).is_integer() else f'{x:g}'


@dataclass
class Comparison:
    rows: dict[str, tuple[int, int]] = field(default_factory=dict)      # compared: rec, rerun
    repeated: dict[str, tuple[int, int]] = field(default_factory=dict)  # republished rows
    differing: dict[str, int] = field(default_factory=dict)
    # Of those, rows one side has and the other lacks: (only recorded, only in the rerun).
    one_sided: dict[str, tuple[int, int]] = field(default_factory=dict)
    lost: tuple[dict, dict] = ({}, {})   # messages each recording lost, by topic
    differences: list[Difference] = field(default_factory=list)        # the first few, ordered

    @property
    def identical(self) -> bool:
        return not any(self.differing.values()) and any(r for r, _ in self.rows.values())

    @property
    def only_lost_rows(self) -> bool:
        """Every difference is a row missing from a recording that lost messages on that
        topic: where both recordings hold a row, it is the same."""
        if self.identical or not any(self.differing.values()):
            return False
        for topic, count in self.differing.items():
            only_recorded, only_rerun = self.one_sided.get(topic, (0, 0))
            if count != only_recorded + only_rerun:
                return False
            if (only_recorded and not self.lost[1].get(topic)) or \
                    (only_rerun and not self.lost[0].get(topic)):
                return False
        return True

    @property
    def first(self) -> Difference | None:
        return self.differences[0] if self.differences else None


def _by_ids(rows: Rows) -> dict[tuple[int, int, int], tuple]:
    return {tuple(k[1:]): tuple(v) for k, v in zip(rows.keys.tolist(), rows.values.tolist())}


def compare_streams(recorded: RecordedStream, rerun: RecordedStream,
                    keep: int = 10) -> Comparison:
    """Compares the first env run of each (a recording holds one run per env process)."""
    result = Comparison(lost=(dict(recorded.lost), dict(rerun.lost)))
    found = []
    for topic in STREAM_TOPICS:
        a_rows, b_rows = recorded.topic_rows(topic), rerun.topic_rows(topic)
        if recorded.run_ids:
            a_rows = a_rows.of_run(recorded.run_ids[0])
        if rerun.run_ids:
            b_rows = b_rows.of_run(rerun.run_ids[0])
        a, b = _by_ids(a_rows), _by_ids(b_rows)
        last: dict[int, tuple[int, int]] = {}
        for i, e, k in a:
            last[i] = max(last.get(i, (-1, -1)), (e, k))
        b = {key: v for key, v in b.items() if key[0] in last and key[1:] <= last[key[0]]}
        result.rows[topic] = (len(a), len(b))
        result.repeated[topic] = (a_rows.repeated, b_rows.repeated)
        differing = [key for key in a.keys() | b.keys() if a.get(key) != b.get(key)]
        result.differing[topic] = len(differing)
        result.one_sided[topic] = (sum(1 for key in differing if key not in b),
                                   sum(1 for key in differing if key not in a))
        found += [Difference(topic, i, e, k, a.get((i, e, k)), b.get((i, e, k)))
                  for i, e, k in differing]
    result.differences = sorted(found, key=Difference.order)[:keep]
    return result


# ------------------------------------------------------------------------------------------------
# What a rerun of a recorded run starts, and whether it may: read from the bag alone.
#
# The recorder stores every node's parameters, the git commit of the sources and the env's
# description in MCAP metadata records (:mod:`rl_bag.metadata`). A rerun starts an env node and an
# agent node with those parameters (seeds included) in a namespace of its own, and is refused
# when it would not run the same code or speak the same contract: another git commit whose
# sources differ (recordings and docs aside), or another contract version. Parameters that would
# touch files of the recorded run (``save_path`` and its checkpoints) are switched off. The nodes
# refuse parameters they do not declare, so a recorded parameter this build's node no longer has
# is left out and one added since the recording takes its default, each named in a note (the
# parameter names a node declares come from the caller: pure, no rclpy).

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
    # A run driven by a Gymnasium client (no agent node, rl_gym): the recorded action rows
    # (steps, num_envs) the rerun steps through RosVectorEnv instead of starting an agent.
    client_actions: np.ndarray | None = None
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


def recorded_client_actions(stream: RecordedStream) -> np.ndarray:
    """The first env run's action rows as a Gymnasium client stepped them: (steps, num_envs)
    of each env's actions in (episode, step) order. A client steps every env at once, so every
    env has the same number of steps; otherwise the run was not a client's one vector step at
    a time, and CannotRerun says so."""
    run = stream.run_ids[0] if stream.run_ids else None
    rows = stream.action.of_run(run) if run is not None else stream.action
    num_envs = int(stream.description.get('num_envs', 1))
    keys, values = rows.keys, rows.values[:, 0]
    per_env = []
    for i in range(num_envs):
        mine = keys[:, 1] == i
        order = np.lexsort((keys[mine, 3], keys[mine, 2]))
        per_env.append(values[mine][order])
    steps = {len(a) for a in per_env}
    if len(steps) != 1 or not steps.pop():
        raise CannotRerun(f'{stream.path}: no agent node in the bag, and its action rows are '
                          f'not a client\'s steps of all {num_envs} envs at once '
                          f'({", ".join(str(len(a)) for a in per_env)} per env): nothing '
                          f'to rerun them with')
    return np.stack(per_env, axis=1)


def plan_rerun(stream: RecordedStream, git_dir: str | None = None,
               namespace: str = '/rerun',
               declared: DeclaredParameters | None = None) -> RerunPlan:
    """``declared``: the parameter names this build's nodes declare (None: every recorded
    parameter is passed on)."""
    params = parameters_of(stream.metadata)
    env = node_with(params, stream.namespace, 'env_id', 'env_node')
    agent = node_with(params, stream.namespace, 'algorithm', 'agent_node')
    client_actions = None
    if env is not None and agent is None and len(stream.action):
        client_actions = recorded_client_actions(stream)
        agent = ('', {})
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
                     targets, client_actions)
    if client_actions is not None:
        plan.notes.append(f'no agent node in the bag: a Gymnasium client drove the run; the '
                          f'rerun steps its {client_actions.shape[0]} recorded steps of '
                          f'actions through RosVectorEnv')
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
        plan.checks.append(f'contract version {version}: read by these nodes (they read '
                           f'{contract.READABLE_VERSIONS_TEXT})')
    load_path = agent_parameters.get('load_path')
    if load_path and not os.path.exists(load_path):
        plan.refusals.append(f'the agent started from {load_path}, which is not there any '
                             f'more (with --force it starts fresh)')
        agent_parameters['load_path'] = ''
    if declared is not None:
        plan.env_parameters = fit_parameters('env', env[0], env_parameters, set(env[1]),
                                             declared('env', env_parameters), plan.notes)
        if client_actions is None:
            plan.agent_parameters = fit_parameters(
                'agent', agent[0], agent_parameters, set(agent[1]),
                declared('agent', agent_parameters), plan.notes)
    if len(stream.run_ids) > 1:
        plan.notes.append(f'the bag holds {len(stream.run_ids)} env runs (a restarted env): '
                          f'only the first is rerun and compared')
    if client_actions is None and not plan.train_episodes and \
            plan.agent_parameters.get('stop_rule', 'none') == 'none':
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


# ------------------------------------------------------------------------------------------------
# ``ros2 bag rerun BAG``: runs a recorded run again and says whether it came out the same.
#
# Starts an env node and an agent node with the parameters (seeds included) recorded in the bag
# (:mod:`rl_bag.rerun`), in a namespace of their own, recorded like any run; the episodes
# start once everything is matched (``rl_runtime.run_launch.start_run``), and the run goes on
# until every env has finished the last episode the bag holds (the agent's recorded
# ``train_episodes`` ends its training as it did). Then the two transition streams are compared
# row by row (:mod:`rl_bag.rerun`): for a seeded run the lock-step is deterministic, so
# they are identical, or the first difference is printed.
#
# Exit status: 0 identical, 1 a bag that cannot be read or a run that failed, 2 refused (another
# git commit or contract version: ``--force`` reruns anyway), 3 different.

EXIT_REFUSED, EXIT_DIFFERENT = 2, 3


def say(label: str, text: str) -> None:
    print(f'{label + ":":<16}{text}', flush=True)


def describe_plan(plan: RerunPlan, stream, bag: str) -> None:
    env, agent = plan.env_parameters, plan.agent_parameters
    driver = (f'{agent.get("algorithm")} agent seed {agent.get("seed")}, train_episodes '
              f'{plan.train_episodes}' if plan.client_actions is None else
              f'a Gymnasium client, {plan.client_actions.shape[0]} steps')
    say('Recorded run', f'{bag} (namespace {plan.namespace}): '
                          f'{stream.description.get("env_id", "?")} x{env.get("num_envs", 1)}, '
                          f'env seed {env.get("seed")}; {driver}; last episode '
                          f'{max(plan.targets.values())}')
    for check in plan.checks:
        say('Checked', check)
    for note in plan.notes:
        say('Note', note)


def declared_parameters(kind: str, recorded: dict) -> set:
    """The parameter names this build's env or agent node declares when started with
    ``recorded`` (its env or algorithm picks the rest of its parameters)."""
    import dataclasses

    if kind == 'env':
        from rl_core.config import ConfigError
        from rl_env_node.env_node import parameter_configs
        try:   # the env node's own rule: its parameters and its env's (any Gymnasium id)
            configs = parameter_configs(recorded)
        except ConfigError as exc:
            raise CannotRerun(f'the recorded env node ran {recorded.get("env_id")!r}, which '
                              f'this build cannot serve: {exc}') from None
    else:
        from rl_agent_node.agent_node import AgentNodeConfig
        from rl_agent_node.algorithms import ALGORITHMS as entries
        from rl_agent_node.convergence import ConvergenceConfig
        choice = recorded.get('algorithm')
        if choice not in entries:
            raise CannotRerun(f'the recorded agent node ran {choice!r}, which this build does '
                              f'not have (it has {", ".join(entries)})')
        configs = [AgentNodeConfig, ConvergenceConfig, entries[choice].config_cls]
    return {f.name for config in configs for f in dataclasses.fields(config)}


def run_again(plan: RerunPlan, namespace: str, output: str, log_dir: str,
              timeout: float) -> tuple[bool, str]:
    """Runs the plan's nodes until every env has finished its last recorded episode; returns
    (whether they got that far, a line on how the run went)."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    from rl_runtime.launching import Launch, NodeExited
    from rl_runtime.monitor import RunMonitor
    from rl_runtime.run_launch import RunDescription, RunStartError, start_run

    recording = Recording(os.path.dirname(output) or '.', name=os.path.basename(output),
                          namespace=namespace, ready_dir=log_dir)
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    try:
        with Launch(log_dir) as launch:
            monitor = RunMonitor(namespace=namespace, name='rerun_monitor')

            def finished() -> bool:
                launch.check_alive()
                done: dict[int, int] = {}
                for e in monitor.episodes:
                    done[e['env_index']] = max(done.get(e['env_index'], -1), e['episode_id'])
                return all(done.get(i, -1) >= last for i, last in plan.targets.items())

            try:
                if plan.client_actions is not None:
                    start = time.monotonic()
                    episodes = step_client(launch, monitor, plan.env_parameters,
                                           plan.client_actions, namespace, recording, log_dir)
                    reached, seconds = True, time.monotonic() - start
                else:
                    start_run(launch, monitor, RunDescription(
                        namespace, plan.env_parameters, plan.agent_parameters,
                        recording=recording))
                    say('Rerunning', f'in {namespace} until every env has finished its last '
                                       f'recorded episode (logs in {log_dir}/, recording to '
                                       f'{recording.bag_dir}/)')
                    start = time.monotonic()
                    reached = monitor.spin_until(finished, timeout)
                    seconds = time.monotonic() - start
                    episodes = len(monitor.episodes)
            except (NodeExited, RunStartError) as exc:
                raise BagError(f'the rerun failed: {exc}') from None
            finally:
                codes = launch.stop_all()   # the nodes' lifecycle through the monitor first
                monitor.destroy_node()
    finally:
        rclpy.try_shutdown()
    stopped = ', '.join(f'{n} (exit {c})' for n, c in codes.items())
    how = (f'{episodes} episodes in {seconds:.1f} s' if reached else
           f'NOT as far as the recording within {timeout:.0f} s ({episodes} episodes)')
    return reached, f'{how}; stopped {stopped}'


def step_client(launch, monitor, env_parameters: dict, client_actions: np.ndarray,
                namespace: str, recording: Recording, log_dir: str) -> int:
    """A recorded client-driven run: the recorder, the env node, then ``client_actions``
    (one row of actions per step) stepped through RosVectorEnv (its first reset starts the
    episodes, seeded by ``env_parameters``); returns the episodes that ended."""
    from rl_gym.envs import RosVectorEnv
    from rl_gym.ros_link import RosEnvError
    from rl_runtime.run_launch import ENV_NODE, RunStartError

    launch.start('recorder', recording.command())
    if not monitor.spin_until(lambda: recording.matched(()) or bool(launch.failed()), 60):
        raise RunStartError('the recorder did not get ready within 60 s')
    launch.check_alive()
    launch.node(*ENV_NODE, namespace=namespace,
                parameters={**env_parameters, 'start': 'on_reset'})
    if not monitor.spin_until(lambda: recording.matched(
            (STATE, REWARD, contract.TOPIC_DESCRIPTION), nodes=(ENV_NODE[1],))
            or bool(launch.failed()), 60):
        raise RunStartError('the recorder did not match the env node within 60 s')
    launch.check_alive()
    say('Rerunning', f'in {namespace}: {client_actions.shape[0]} steps through '
                       f'RosVectorEnv (logs in {log_dir}/, recording to {recording.bag_dir}/)')
    ended = 0
    try:
        envs = RosVectorEnv(namespace=namespace, timeout=30.0)
        try:
            envs.reset()
            # The client's action writer has matched the recorder's reader; until the
            # recorder has matched it too (discovery is asymmetric), its first actions would
            # miss the bag.
            if not monitor.spin_until(lambda: recording.matched((ACTION,))
                                      or bool(launch.failed()), 60):
                raise RunStartError("the recorder did not match the client's actions within "
                                    '60 s')
            launch.check_alive()
            integer = np.issubdtype(envs.single_action_space.dtype, np.integer)
            for actions in client_actions:
                _, _, terminated, truncated, _ = envs.step(
                    actions.astype(np.int64) if integer else actions)
                ended += int((terminated | truncated).sum())
        finally:
            envs.close()
    except RosEnvError as exc:
        raise RunStartError(f'the client lost the env node: {exc}') from None
    return ended


def describe_comparison(result: Comparison) -> None:
    say('Compared', 'rows by (env, episode, step) up to where the recording ends; '
                      'republished rows count once')
    for topic in STREAM_TOPICS:
        recorded, rerun = result.rows[topic]
        again = result.repeated[topic]
        state = 'identical' if not result.differing[topic] else \
            f'{result.differing[topic]} differ'
        print(f'  {topic:<7} {recorded:7d} recorded, {rerun:7d} rerun: {state} '
              f'(republished: {again[0]} recorded, {again[1]} rerun)')
    for side, lost in zip(('the recording', "the rerun's recording"), result.lost):
        if lost:
            say('Lost', f'{side} lacks messages (publisher sequence numbers skip): '
                          + ', '.join(f'{t} {n}' for t, n in sorted(lost.items())))
    if result.identical:
        say('Result', 'IDENTICAL: the rerun reproduced the recorded transition stream')
    elif not any(r for r, _ in result.rows.values()):
        say('Result', 'NOTHING COMPARED: the recording has no stream rows this build reads')
    elif result.only_lost_rows:
        say('Result', f'DIFFERENT only by {sum(result.differing.values())} rows a recording '
                        f'lost (see Lost): every row both hold is the same; the first missing '
                        f'at {result.first.text()}')
    else:
        say('Result', f'DIFFERENT: {sum(result.differing.values())} rows differ; the first '
                        f'at {result.first.text()}')
