"""``ros2 run rl_bag rerun BAG``: runs a recorded run again and says whether it came out the same.

Starts an env node and an agent node with the parameters (seeds included) recorded in the bag
(:mod:`rl_bag.rerun_plan`), in a namespace of their own, recorded like any run; the episodes
start once everything is matched (``rl_runtime.run_launch.start_run``), and the run goes on
until every env has finished the last episode the bag holds (the agent's recorded
``train_episodes`` ends its training as it did). Then the two transition streams are compared
row by row (:mod:`rl_bag.stream_compare`): for a seeded run the lock-step is deterministic, so
they are identical, or the first difference is printed.

Exit status: 0 identical, 1 a bag that cannot be read or a run that failed, 2 refused (another
git commit or contract version: ``--force`` reruns anyway), 3 different.
"""
from __future__ import annotations

import argparse
import os
import sys
import time

from rl_bag.cli_common import guarded
from rl_bag.launch import Recording, default_bag_name
from rl_bag.reader import BagError
from rl_bag.recorded_stream import STREAM_TOPICS, read_stream
from rl_bag.rerun_plan import CannotRerun, RerunPlan, plan_rerun
from rl_bag.stream_compare import Comparison, compare_streams

EXIT_REFUSED, EXIT_DIFFERENT = 2, 3


def _line(label: str, text: str) -> None:
    print(f'{label + ":":<16}{text}', flush=True)


def describe_plan(plan: RerunPlan, stream, bag: str) -> None:
    env, agent = plan.env_parameters, plan.agent_parameters
    _line('Recorded run', f'{bag} (namespace {plan.namespace}): '
                          f'{stream.description.get("env_id", "?")} x{env.get("num_envs", 1)}, '
                          f'env seed {env.get("seed")}; {agent.get("algorithm")} agent seed '
                          f'{agent.get("seed")}, train_episodes {plan.train_episodes}; last '
                          f'episode {max(plan.targets.values())}')
    for check in plan.checks:
        _line('Checked', check)
    for note in plan.notes:
        _line('Note', note)


def declared_parameters(kind: str, recorded: dict) -> set:
    """The parameter names this build's env or agent node declares when started with
    ``recorded`` (its env or algorithm picks the rest of its parameters)."""
    import dataclasses

    if kind == 'env':
        from rl_env_node.env_node import EnvNodeConfig
        from rl_env_node.envs.registry import ENVIRONMENTS as entries
        configs, choice = [EnvNodeConfig], recorded.get('env_id')
    else:
        from rl_agent_node.agent_node import AgentNodeConfig
        from rl_agent_node.algorithms import ALGORITHMS as entries
        from rl_agent_node.convergence import ConvergenceConfig
        configs, choice = [AgentNodeConfig, ConvergenceConfig], recorded.get('algorithm')
    if choice not in entries:
        raise CannotRerun(f'the recorded {kind} node ran {choice!r}, which this build does not '
                          f'have (it has {", ".join(entries)})')
    configs.append(entries[choice].config_cls)
    return {f.name for config in configs for f in dataclasses.fields(config)}


def run_again(plan: RerunPlan, namespace: str, output: str, log_dir: str,
              timeout: float) -> tuple[bool, str]:
    """Runs the plan's nodes until every env has finished its last recorded episode; returns
    (whether they got that far, a line on how the run went)."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    from rl_runtime.launching import Launch, NodeExited
    from rl_runtime.monitor import RunMonitor
    from rl_runtime.run_launch import RunStartError, start_run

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
                start_run(launch, monitor, namespace, env_parameters=plan.env_parameters,
                          agent_parameters=plan.agent_parameters,
                          recorder_command=recording.command(),
                          recorder_ready=recording.matched)
                _line('Rerunning', f'in {namespace} until every env has finished its last '
                                   f'recorded episode (logs in {log_dir}/, recording to '
                                   f'{recording.bag_dir}/)')
                start = time.monotonic()
                reached = monitor.spin_until(finished, timeout)
                seconds = time.monotonic() - start
            except (NodeExited, RunStartError) as exc:
                raise BagError(f'the rerun failed: {exc}') from None
            finally:
                monitor.destroy_node()
                codes = launch.stop_all()
    finally:
        rclpy.try_shutdown()
    stopped = ', '.join(f'{n} (exit {c})' for n, c in codes.items())
    how = (f'{len(monitor.episodes)} episodes in {seconds:.1f} s' if reached else
           f'NOT as far as the recording within {timeout:.0f} s '
           f'({len(monitor.episodes)} episodes)')
    return reached, f'{how}; stopped {stopped}'


def describe_comparison(result: Comparison) -> None:
    _line('Compared', 'rows by (env, episode, step) up to where the recording ends; '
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
            _line('Lost', f'{side} lacks messages (publisher sequence numbers skip): '
                          + ', '.join(f'{t} {n}' for t, n in sorted(lost.items())))
    if result.identical:
        _line('Result', 'IDENTICAL: the rerun reproduced the recorded transition stream')
    elif not any(r for r, _ in result.rows.values()):
        _line('Result', 'NOTHING COMPARED: the recording has no stream rows this build reads')
    elif result.only_lost_rows:
        _line('Result', f'DIFFERENT only by {sum(result.differing.values())} rows a recording '
                        f'lost (see Lost): every row both hold is the same; the first missing '
                        f'at {result.first.text()}')
    else:
        _line('Result', f'DIFFERENT: {sum(result.differing.values())} rows differ; the first '
                        f'at {result.first.text()}')


def main(args=None) -> int:
    parser = argparse.ArgumentParser(prog='rerun', description=__doc__.split('\n\n')[0])
    parser.add_argument('bag', help='bag directory or .mcap file')
    parser.add_argument('--force', action='store_true',
                        help='rerun even when the git commit or the contract version differs')
    parser.add_argument('--namespace', default='/rerun', help='namespace of the new run')
    parser.add_argument('--bag-namespace', help='the recorded run, when the bag holds several')
    parser.add_argument('--output', help='bag of the rerun (default: bags/<bag name>_rerun_'
                                         '<date>-<time>)')
    parser.add_argument('--log-dir', default=os.path.join('log', 'rerun'))
    parser.add_argument('--git-dir', default=None,
                        help='the work tree to compare the recorded commit with (default: here)')
    parser.add_argument('--timeout', type=float, default=600.0,
                        help='seconds the rerun may take (default 600)')
    options = parser.parse_args(args)

    def body() -> int:
        stream = read_stream(options.bag, options.bag_namespace, any_contract=True)
        try:
            plan = plan_rerun(stream, options.git_dir, options.namespace,
                              declared_parameters)
        except CannotRerun as exc:
            raise BagError(str(exc)) from None
        if plan.refusals and not options.force:
            for refusal in plan.refusals:
                print(f'rerun: refused: {refusal}', file=sys.stderr)
            print('rerun: --force reruns anyway', file=sys.stderr)
            return EXIT_REFUSED
        describe_plan(plan, stream, options.bag)
        for refusal in plan.refusals:
            _line('Forced', refusal)
        name = os.path.basename(os.path.normpath(options.bag)) or 'bag'
        output = options.output or os.path.join('bags', default_bag_name(f'{name}_rerun'))
        reached, how = run_again(plan, options.namespace, output, options.log_dir,
                                 options.timeout)
        _line('Rerun', how)
        result = compare_streams(stream, read_stream(output, options.namespace))
        describe_comparison(result)
        return 0 if result.identical and reached else EXIT_DIFFERENT

    return guarded('rerun', body)


if __name__ == '__main__':
    raise SystemExit(main())
