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
    """(the resets' ControlCalls, the lines it logged, its clock)"""
    clock, lines = Clock(), []
    return ControlCalls('resets', 'reset called', locked, lines.append, period=5.0,
                        clock=clock), lines, clock


def accounted(lines) -> int:
    """The calls the lines account for: the one each names, plus the ones it says it skipped."""
    return sum((0 if re.match(r'reset called: \d+ more call', line) else 1) +
               sum(int(n) for n in re.findall(r'(\d+) more call', line)) for line in lines)


def test_an_unlocked_call_is_accepted_counted_and_logged():
    control, lines, _ = calls()
    assert control.refusal() is None
    control.called(True, 'episodes restarted')
    assert lines == ['reset called: episodes restarted']
    assert control.counters == {'resets': 1, 'resets_refused': 0}


def test_a_locked_call_is_refused_naming_the_lock():
    control, lines, _ = calls(locked=True)
    reason = control.refusal()
    assert LOCK_PARAMETER in reason
    control.called(False, f'refused: {reason}')
    assert lines == [f'reset called: refused: {reason}']
    assert control.counters == {'resets': 0, 'resets_refused': 1}


def test_a_flood_is_counted_whole_and_logged_once_per_period():
    control, lines, clock = calls()
    for i in range(1165):              # a flood: 20 a second for about a minute
        clock.now += 0.05
        control.called(True, f'restart {i}')
        if i % 20 == 0:                # the node's periodic flush (its diagnostics timer)
            control.flush()
    flood_lines = len(lines)
    while len(lines) == flood_lines and clock.now < 200:
        clock.now += 1.0
        control.flush()
    assert control.counters['resets'] == 1165
    assert len(lines) <= 1 + 1165 * 0.05 / 5.0 + 1   # one a period, plus the last
    assert accounted(lines) == 1165                  # every call is in a line
    assert lines[-1].endswith('the last: restart 1164)')
    clock.now += 10.0
    control.flush()
    assert len(lines) == flood_lines + 1             # nothing left to say


def test_the_lines_split_accepted_and_refused_calls():
    control, lines, clock = calls()
    control.called(True, 'first')
    control.called(False, 'refused')
    control.called(False, 'refused')
    control.flush()
    assert lines == ['reset called: first']          # the period is not over
    clock.now += 5.0
    control.flush()
    assert lines[-1] == ('reset called: 2 more call(s) since the last line (0 accepted, '
                         '2 refused; the last: refused)')
    assert control.counters == {'resets': 1, 'resets_refused': 2}
    clock.now += 5.0
    control.called(True, 'later')
    assert lines[-1] == 'reset called: later'
