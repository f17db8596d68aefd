"""What the command-line tools share: one way to fail, with a sentence and no traceback."""
from __future__ import annotations

import os
import sys

from rl_bag.reader import BagError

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
