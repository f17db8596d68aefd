"""``bag VERB ...``: the one command of the bag tools, with ``ros2 bag``'s verbs.

``record`` and ``play`` start the recorder and the player nodes (their options go straight into
their typed configs: :mod:`rl_runtime.command_line`); ``info``, ``analyze``, ``learn``,
``recover`` and ``reindex`` read the bag alone, no ROS graph; ``rerun`` runs a recorded run
again. Every verb refuses an option it does not know, naming those it has. ``scripts/ros2 bag
VERB ...`` runs this command, as ``ros2 bag VERB ...`` would.
"""
from __future__ import annotations

import contextlib
import os
import sys
import time
from collections import Counter

from rl_agent_node import checkpoints
from rl_bag.launch import default_bag_name
from rl_bag.metadata import METADATA_FILENAME, recorded_metadata
from rl_bag.offline import METHODS, TABULAR, learn, read_stream, report
from rl_bag.player import OPTIONS as PLAY_OPTIONS, PlayerConfig, PlayerNode
from rl_bag.plots import write_report
from rl_bag.reader import Bag, BagError, reindex
from rl_bag.recorder import (OPTIONS as RECORD_OPTIONS, RecorderConfig, RecorderNode,
                             use_fast_announcements)
from rl_bag.rerun import (CannotRerun, EXIT_DIFFERENT, EXIT_REFUSED, compare_streams,
                          declared_parameters, describe_comparison, describe_plan, plan_rerun,
                          run_again, say)
from rl_bag.run_data import load_run
from rl_bag.summary import summary_text
from rl_bag.writer import BagCutShort, EXIT_BAG_CUT_SHORT, recover
from rl_core.config import ConfigError
from rl_runtime.command_line import (StrictParser, build_parser, parse_overrides, refused,
                                     run_with_overrides)

LEARN_DOC = ('A Q-table learned offline from a bag\'s transitions alone, saved as an agent '
             'checkpoint (agent_node -p load_path:=FILE starts from it).')
RERUN_DOC = ('Runs a recorded run again with its parameters and seeds and says whether it came '
             'out the same (exit 0 identical, 1 unreadable bag or failed run, 2 refused, '
             '3 different).')
EXIT_BAD_BAG = 1


def guarded(program: str, body) -> int:
    """Runs ``body()``; a bag that cannot be read ends the program with one clear line on
    stderr and exit status 1, whatever went wrong inside."""
    try:
        return body()
    except BrokenPipeError:
        # The reader of our output went away (``info BAG | head``): nothing is wrong here.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except BagError as exc:
        print(f'{program}: {exc}', file=sys.stderr)
    except (OSError, ValueError, KeyError, IndexError, MemoryError, UnicodeError) as exc:
        print(f'{program}: cannot read the bag: {type(exc).__name__}: {exc}', file=sys.stderr)
    except KeyboardInterrupt:
        print(f'{program}: interrupted', file=sys.stderr)
        return 130
    return EXIT_BAD_BAG


# ------------------------------------------------------------------------------------------------
# ``ros2 bag info BAG``: what ``ros2 bag info`` prints, for any bag or .mcap file,
# including one cut off by a crash (then it says how much was recovered).

def _size(n: int) -> str:
    for unit in ('B', 'KiB', 'MiB', 'GiB'):
        if n < 1024 or unit == 'GiB':
            return f'{n:.1f} {unit}' if unit != 'B' else f'{n} B'
        n /= 1024
    return f'{n:.1f} TiB'


def _stamp(ns: int) -> str:
    seconds, rest = divmod(ns, 10**9)
    return (time.strftime('%b %d %Y %H:%M:%S', time.localtime(seconds)) +
            f'.{rest // 10**6:03d} ({seconds}.{rest // 10**6:03d})')


def describe(path: str) -> str:
    bag = Bag(path)
    counts, first, last = Counter(), None, None
    for message in bag.messages():
        counts[message.topic] += 1
        first = message.log_time if first is None else min(first, message.log_time)
        last = message.log_time if last is None else max(last, message.log_time)
    profiles = {r.profile for r in bag.reports}
    recorded = [m for r in bag.reports if (m := recorded_metadata(r.metadata_records))]
    distro = next((m.ros_distro for m in recorded if m.ros_distro), '')
    topics = sorted(set(counts) | set(bag.channels))
    lines = [
        'Files:             ' + '\n                   '.join(
            os.path.basename(f) for f in bag.files),
        f'Bag size:          {_size(sum(os.path.getsize(f) for f in bag.files))}',
        'Storage id:        mcap' + ('' if profiles == {'ros2'} else
                                     f' (profile {", ".join(sorted(profiles)) or "?"})'),
        f'ROS Distro:        {distro or "unknown"}',
    ]
    if first is None:
        lines += ['Duration:          0.000s', 'Start:             n/a', 'End:               n/a']
    else:
        lines += [f'Duration:          {(last - first) / 1e9:.3f}s',
                  f'Start:             {_stamp(first)}',
                  f'End:               {_stamp(last)}']
    lines.append(f'Messages:          {sum(counts.values())}')
    width = max((len(t) for t in topics), default=0)
    entries = []
    for topic in topics:
        channel = bag.channels.get(topic)
        kind = channel.schema.name if channel and channel.schema else '?'
        fmt = channel.message_encoding if channel else '?'
        entries.append(f'Topic: {topic:<{width}} | Type: {kind} | Count: {counts[topic]} | '
                       f'Serialization Format: {fmt}')
    lines.append('Topic information: ' + '\n                   '.join(entries))
    note = bag.recovery_note()
    if note:
        lines.append('Recovered:         ' + '\n                   '.join(note.splitlines()))
    return '\n'.join(lines) + '\n'


def info_verb(args) -> int:
    parser = StrictParser(prog='bag info', description='What a bag holds, as ros2 bag info '
                                                       'prints it (a crashed bag too).')
    parser.add_argument('bag', nargs='+', help='bag directory or .mcap file')
    options = parser.parse_args(args)

    def body() -> int:
        for index, path in enumerate(options.bag):
            text = describe(path)
            sys.stdout.write(('\n' if index else '') + text)   # a blank line between bags
        return 0

    return guarded('info', body)


# ------------------------------------------------------------------------------------------------
# ``ros2 bag analyze BAG``: a summary, CSV tables and figures for the kind of run the bag
# holds (FrozenLake: learning curve and Q-table; bandit: regret, optimal pulls, pulls per arm),
# straight from the bag (no ROS graph needed; works on a bag cut off by a crash).

def default_output(bag: str) -> str:
    return os.path.join('results', os.path.basename(os.path.normpath(bag)) or 'bag')


def analyze_verb(args) -> int:
    parser = StrictParser(
        prog='bag analyze', description='A summary, CSV tables and figures of a recorded run, '
                                        'from the bag alone.')
    parser.add_argument('bag', help='bag directory or .mcap file')
    parser.add_argument('-o', '--output', help='directory for the outputs '
                                               '(default: results/<bag name>)')
    parser.add_argument('-n', '--namespace', help='run namespace when the bag holds several')
    options = parser.parse_args(args)

    def body() -> int:
        run = load_run(options.bag, options.namespace)
        out = options.output or default_output(options.bag)
        paths, stats = write_report(run, out)
        sys.stdout.write(summary_text(stats))
        print('Wrote: ' + ', '.join(sorted(paths.values())))
        return 0

    return guarded('analyze', body)


def record_verb(args) -> int:
    parser = build_parser(RecorderConfig, RECORD_OPTIONS, 'bag record',
                          'Record topics to a rosbag2-compatible MCAP bag.')
    parser.add_argument('-a', '--all', action='store_true',
                        help='record every topic of the recorder\'s namespace (also what no '
                             'TOPIC and no --regex records)')
    parser.add_argument('-s', '--storage', choices=('mcap',), default='mcap',
                        help='storage format (mcap, the one supported)')
    try:
        overrides, ros_args, flags = parse_overrides(RecorderConfig, RECORD_OPTIONS, args,
                                                     'bag record', parser=parser)
    except ConfigError as exc:
        return refused('recorder', exc)
    if flags.all and (overrides.get('topics') or overrides.get('regex')):
        parser.error('-a/--all records every topic: no TOPIC, --topics or --regex with it')
    use_fast_announcements()   # before rclpy.init creates the participant
    recorders = []

    def recorder(given) -> RecorderNode:
        recorders.append(RecorderNode(given))
        return recorders[-1]
    try:
        code = run_with_overrides(recorder, 'recorder', overrides, ros_args, RecorderConfig)
        cut_short = recorders[0].writer.cut_short if recorders else ''
    except BagCutShort as exc:      # raised while recording (the bag is closed already)
        cut_short = str(exc)
    if not cut_short:
        return code
    with contextlib.suppress(OSError):      # stderr may be a log file on the full disk
        print(f'recorder: {cut_short}', file=sys.stderr, flush=True)
    return EXIT_BAG_CUT_SHORT


def play_verb(args) -> int:
    try:
        overrides, ros_args, _ = parse_overrides(PlayerConfig, PLAY_OPTIONS, args, 'bag play',
                                                 'Replay a bag.')
    except ConfigError as exc:
        return refused('player', exc)
    use_fast_announcements()   # before rclpy.init creates the participant
    return run_with_overrides(PlayerNode, 'player', overrides, ros_args, PlayerConfig)


def learn_verb(args) -> int:
    parser = StrictParser(prog='bag learn', description=LEARN_DOC)
    parser.add_argument('bag', help='bag directory or .mcap file')
    parser.add_argument('--out', help='the checkpoint to write (default: '
                                      'results/<bag name>/agent.npz)')
    parser.add_argument('--method', choices=METHODS, default='replay',
                        help='replay: the agent\'s update replayed --passes times; '
                             'fitted_q: fitted Q iteration (value iteration on the empirical '
                             'model) to its fixed point')
    parser.add_argument('--passes', type=int, default=10,
                        help='passes over the transitions (replay; default 10)')
    parser.add_argument('--algorithm', choices=TABULAR, default=None,
                        help='the learner replayed (default: the recorded agent\'s when it is '
                             'one of these, else q_learning)')
    parser.add_argument('--schedule', choices=('visits', 'recorded'), default='visits',
                        help='replay step sizes: visits (default): max(learning_rate_min, '
                             '1/n^learning_rate_exponent) for the n-th update of an entry, '
                             'counted over all passes; recorded: the agent\'s own schedule (one '
                             'pass over its training episodes repeats its learning)')
    parser.add_argument('--epsilon', type=float, default=None,
                        help='exploration rate saved in the checkpoint (default: the recorded '
                             'agent\'s epsilon_min)')
    parser.add_argument('-n', '--namespace', help='run namespace when the bag holds several')
    options = parser.parse_args(args)
    if options.passes < 1:
        parser.error('--passes must be at least 1')
    if options.epsilon is not None and not 0.0 <= options.epsilon <= 1.0:
        parser.error('--epsilon must lie in [0, 1]')

    def body() -> int:
        stream = read_stream(options.bag, options.namespace)
        learner, data, how = learn(stream, options.method, options.passes, options.epsilon,
                                   options.schedule, options.algorithm)
        out = options.out or os.path.join(default_output(options.bag), 'agent.npz')
        os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
        checkpoints.save(out, checkpoints.AgentState(learner.kind, extra={
            'learned_from': os.path.abspath(options.bag), 'namespace': stream.namespace,
            'method': options.method, 'passes': options.passes if options.method ==
            'replay' else 0, 'schedule': options.schedule, 'transitions': len(data)}),
            learner)
        label = options.method if options.method == 'fitted_q' else \
            f'replay of {learner.kind}, {options.passes} passes'
        sys.stdout.write(report(stream, learner, data, how, label, out))
        return 0

    return guarded('learn', body)


def rerun_verb(args) -> int:
    parser = StrictParser(prog='bag rerun', description=RERUN_DOC)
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
            say('Forced', refusal)
        name = os.path.basename(os.path.normpath(options.bag)) or 'bag'
        output = options.output or os.path.join('bags', default_bag_name(f'{name}_rerun', 'bags'))
        reached, how = run_again(plan, options.namespace, output, options.log_dir,
                                 options.timeout)
        say('Rerun', how)
        result = compare_streams(stream, read_stream(output, options.namespace))
        describe_comparison(result)
        return 0 if result.identical and reached else EXIT_DIFFERENT

    return guarded('rerun', body)


def recover_verb(args) -> int:
    parser = StrictParser(prog='bag recover', description='Repairs a recording cut off by a '
                                                         'crash, in place.')
    parser.add_argument('bag', help='bag directory or one .mcap file')
    options = parser.parse_args(args)

    def body() -> int:
        for line in recover(options.bag):
            print(line)
        if os.path.isdir(options.bag):
            print(f'now rebuild its metadata.yaml: ros2 bag reindex {options.bag}')
        return 0

    return guarded('recover', body)


def reindex_verb(args) -> int:
    parser = StrictParser(prog='bag reindex', description='Rebuilds metadata.yaml from the '
                                                         'bag\'s .mcap files.')
    parser.add_argument('bag', help='bag directory')
    options = parser.parse_args(args)

    def body() -> int:
        metadata, notes = reindex(options.bag)
        print(f'wrote {os.path.join(options.bag, METADATA_FILENAME)}: '
              f'{metadata.message_count} messages on {len(metadata.topics)} topics in '
              f'{len(metadata.files)} file(s), {metadata.duration / 1e9:.3f} s')
        for note in notes:
            print(f'warning: {note}', file=sys.stderr)
        return 0

    return guarded('reindex', body)


# ros2 bag's verbs.
VERBS = {'record': record_verb, 'play': play_verb, 'info': info_verb, 'analyze': analyze_verb,
         'learn': learn_verb, 'rerun': rerun_verb, 'recover': recover_verb,
         'reindex': reindex_verb}
USAGE = f'usage: bag {{{",".join(VERBS)}}} ...  (bag VERB --help lists its options)'


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] in (['-h'], ['--help']):
        print(USAGE)
        return 0
    if not argv or argv[0] not in VERBS:
        print(USAGE, file=sys.stderr)
        if argv:
            print(f'bag: no verb {argv[0]!r}; supported: {", ".join(VERBS)}', file=sys.stderr)
        return 2
    return VERBS[argv[0]](argv[1:])


if __name__ == '__main__':
    raise SystemExit(main())
