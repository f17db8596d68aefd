"""``ros2 run rl_bag analyze BAG``: a summary, CSV tables and figures for the kind of run the bag
holds (FrozenLake: learning curve and Q-table; bandit: regret, optimal pulls, pulls per arm),
straight from the bag (no ROS graph needed; works on a bag cut off by a crash)."""
from __future__ import annotations

import argparse
import os
import sys

from rl_bag.cli_common import guarded
from rl_bag.report import write_report
from rl_bag.run_data import load_run
from rl_bag.summary import summary_text


def default_output(bag: str) -> str:
    return os.path.join('results', os.path.basename(os.path.normpath(bag)) or 'bag')


def main(args=None) -> int:
    parser = argparse.ArgumentParser(
        prog='analyze', description='A summary, CSV tables and figures of a recorded run, from '
                                    'the bag alone.')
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


if __name__ == '__main__':
    raise SystemExit(main())
