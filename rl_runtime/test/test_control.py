"""Control calls from outside: each counted, refused when locked, and logged at most once per
period with the count of the calls in between (no ROS)."""
import re

from rl_runtime.control import LOCK_PARAMETER, ControlCalls


class Clock:
    def __init__(self):
        self.now = 100.0

    def __call__(self):
        return self.now


def calls(locked=False):
    clock = Clock()
    return ControlCalls('resets', 'reset called', locked, period=5.0, clock=clock), clock


def accounted(lines) -> int:
    """The calls the lines account for: the one each names, plus the ones it says it skipped."""
    skipped = re.compile(r'(\d+) more call')
    return sum((0 if re.match(r'reset called: \d+ more', line) else 1) +
               sum(int(n) for n in skipped.findall(line)) for line in lines)


def test_an_unlocked_call_is_accepted_counted_and_logged():
    control, _ = calls()
    assert control.refusal() is None
    assert control.called(True, 'episodes restarted') == 'reset called: episodes restarted'
    assert control.counters == {'resets': 1, 'resets_refused': 0}


def test_a_locked_call_is_refused_naming_the_lock():
    control, _ = calls(locked=True)
    reason = control.refusal()
    assert LOCK_PARAMETER in reason
    assert control.called(False, f'refused: {reason}') == f'reset called: refused: {reason}'
    assert control.counters == {'resets': 0, 'resets_refused': 1}


def test_a_flood_is_counted_whole_and_logged_once_per_period():
    control, clock = calls()
    lines = []
    for i in range(1165):              # the flood: 20 a second for about a minute
        clock.now += 0.05
        line = control.called(True, f'restart {i}')
        lines += [line] if line else []
        if i % 20 == 0:                # the node's periodic flush (its diagnostics timer)
            line = control.flush()
            lines += [line] if line else []
    line = None
    while line is None and clock.now < 200:
        clock.now += 1.0
        line = control.flush()
    lines.append(line)
    assert control.counters['resets'] == 1165
    assert len(lines) <= 1165 * 0.05 / 5.0 + 2      # one a period, plus the first and the last
    assert accounted(lines) == 1165                  # every call is in a line
    assert lines[-1].endswith('the last: restart 1164)')
    assert control.flush() is None                   # nothing left to say


def test_the_lines_split_accepted_and_refused_calls():
    control, clock = calls()
    control.called(True, 'first')
    control.locked = True
    control.called(False, 'refused')
    control.called(False, 'refused')
    assert control.flush() is None                   # the period is not over
    clock.now += 5.0
    assert control.flush() == (f'reset called: 2 more call(s) since the last line (0 accepted, '
                               f'2 refused; the last: refused)')
    assert control.counters == {'resets': 1, 'resets_refused': 2}
    clock.now += 5.0
    assert control.called(True, 'later') == 'reset called: later'
