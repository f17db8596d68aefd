"""What the demos of one env node and one agent node share: the recorded run around their own
steps, the greedy sample that ends it, and the agent's own count of its env steps."""
from __future__ import annotations

import dataclasses
from typing import Callable

from rl_bag.launch import Recording, default_bag_name
from rl_bag.run_data import first_started
from rl_runtime.launching import Launch, NodeExited
from rl_runtime.monitor import RunMonitor
from rl_runtime.run_launch import AGENT_STATUS, RunDescription, RunStartError, start_run
from rl_runtime.stepping import Stepping


def run_recorded(program: str, args, run: RunDescription, started: str, per_env: int,
                 body: Callable[[Launch, RunMonitor], None]) -> None:
    """Records ``run`` to a bag under ``bags/`` (``args.bag``, unless ``args.no_record``),
    starts it, prints ``started``, then ``body(launch, monitor)``; then stops every process
    and says how each ended. A bag cut short (a full disk) is said, and the run goes on
    without it. NodeExited and RunStartError end the program with their sentence."""
    def bag_ended(recorder) -> None:
        print(f'{program}: the bag ended early, the run goes on without it: '
              f'{Recording.why_ended(recorder.log())}', flush=True)
    recording = None if args.no_record else Recording(
        'bags', name=args.bag or default_bag_name(program, 'bags'), namespace=args.namespace,
        ready_dir=args.log_dir, parameters={'eval_per_env': per_env})
    with Launch(args.log_dir) as launch:
        monitor = RunMonitor(namespace=args.namespace)
        try:
            start_run(launch, monitor, dataclasses.replace(
                run, recording=recording, on_recorder_end=bag_ended))
            if recording:
                print(f'recording to {recording.bag_dir}/', flush=True)
            print(started, flush=True)
            body(launch, monitor)
        except (NodeExited, RunStartError) as exc:
            raise SystemExit(f'{program}: {exc}') from None
        finally:
            # The agent, the env (first deactivated and shut down through the monitor's
            # lifecycle clients, so before the monitor goes), then the recorder: the bag
            # closes with the evaluation.
            codes = launch.stop_all()
            monitor.destroy_node()
            launch.report_ended()   # a bag that could not be closed at the end either
            print('stopped: ' + ', '.join(f'{n} (exit {c})' for n, c in codes.items()))
            if recording is not None:
                print(f'bag: {recording.bag_dir}/  (make info BAG={recording.bag_dir}; '
                      f'make analyze BAG={recording.bag_dir}; '
                      f'make play BAG={recording.bag_dir})')


def wait_for(launch: Launch, monitor: RunMonitor, predicate) -> None:
    """Spins until ``predicate()``; raises NodeExited if a node of the launch ended."""
    while not monitor.spin_until(lambda: predicate() or bool(launch.failed()), 1.0):
        launch.report_ended()
    launch.check_alive()


def greedy_sample(launch: Launch, monitor: RunMonitor, per_env: int,
                  num_envs: int) -> list[dict]:
    """The first ``per_env`` evaluation episodes each env started (the same ones on every run
    of the same seeds)."""
    envs = range(num_envs)
    print(f'evaluating the greedy policy: the first {per_env} episodes each of the '
          f'{num_envs} envs starts ({per_env * num_envs}) ...', flush=True)
    wait_for(launch, monitor, lambda: first_started(
        monitor.evaluation_episodes(), per_env, envs) is not None)
    return first_started(monitor.evaluation_episodes(), per_env, envs)


def counted(monitor: RunMonitor, mode: str) -> Stepping:
    """The agent's own count of its env steps in ``mode`` at its latest diagnostics (none
    before the first)."""
    return Stepping.of(monitor.status(AGENT_STATUS), mode) or Stepping()


def agent_stepping(launch: Launch, monitor: RunMonitor) -> tuple[Stepping, Stepping]:
    """The agent's counts of its training and its evaluation steps, from its first
    diagnostics since the sample that counted an evaluation step (training's count is final
    then)."""
    before = monitor.status(AGENT_STATUS)
    wait_for(launch, monitor, lambda: monitor.status(AGENT_STATUS) is not before
             and counted(monitor, 'eval').steps > 0)
    return counted(monitor, 'train'), counted(monitor, 'eval')


def stepping_lines(train: Stepping | None, evaluation: Stepping,
                   counted_by: str = 'the agent\'s count of the actions it chose') -> list[str]:
    """How the demos print the agents' counts (agent_stepping)."""
    lines = [f'env steps ({counted_by}):']
    if train is not None:
        lines.append(f'  training    {train.text()}')
    return lines + [f'  evaluation  {evaluation.text()} (to the first diagnostics after the '
                    'sample)']
