"""The argument parser of every command line here: strict, as ros2cli's verbs are."""
from __future__ import annotations

import argparse


class StrictParser(argparse.ArgumentParser):
    """Refuses what it does not know, naming the options it does."""

    def error(self, message):
        if message.startswith('unrecognized arguments'):
            supported = sorted({s for a in self._actions for s in a.option_strings})
            message += f'\n{self.prog} supports: {", ".join(supported)}'
        self.exit(2, f'{self.format_usage()}{self.prog}: error: {message}\n')
