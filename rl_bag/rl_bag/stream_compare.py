"""Two recordings of a run compared row by row: is the rerun's transition stream the recorded one?

Rows are compared by their ids ``(env_index, episode_id, step_id)`` on each of ``state``,
``reward`` and ``action``, each row once (a republished state and its reward, and the answer
given again, are the same rows); the run ids (random per env process) and the message counters
are not compared. The rerun is compared up to where the recording ends, per topic and env: it
may run on a little longer. Differences are ordered by episode, step and topic (a step's reward
and state come before the action that answers it), so the first is where the runs part.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from rl_bag.recorded_stream import ACTION, REWARD, STATE, STREAM_TOPICS, VALUE_FIELDS, \
    RecordedStream, Rows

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
