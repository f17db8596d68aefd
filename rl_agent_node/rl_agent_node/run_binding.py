"""Which env run an agent follows on one env stream: the binding rules, pure (no ROS).

The agent node (a thin adapter) hands over what it observes: each decoded description with its
writer's participant (the GUID prefix of the writer's GID, ``writer_ids.participant``), and
what the graph shows of the description topic's writers (:class:`Graph`). The rules:

* Only the env node the user named (namespace and node) is followed (the rule
  ``rl_runtime.node_binding`` states for every reader of a named node): a description whose
  writer's participant the graph shows as another node (a replayed bag's player, a rogue that
  names itself in the description) is refused; one whose node the graph does not know yet
  waits until it does.
* A run belongs to the first of the named node's participants that published it: a copy of
  it from any other participant is refused. Arrival order alone decides nothing: a copy
  that arrives before its writer's node is known waits beside the original, and only the
  graph's word makes either the owner.
* A run followed is left only when its participant has left the graph (or on the user's
  word, :meth:`release`), never after silence: a stalled env or agent is no reason to switch.
  Then the named node's earliest waiting description is followed: a restarted env.
* A new run announced by the participant followed is the env node rebuilt in its own process
  (a managed node's cleanup and configure): it is followed at once, as a restarted env's
  (no other participant can write as that one); a late description of a run it left is
  refused.
* Waiting descriptions are kept one per participant (its latest), at most MAX_CANDIDATES; each
  description costs a few dictionary and set look-ups, and once a writer the graph shows as
  another node has been refused, its descriptions are refused unread
  (:meth:`refused_unread`). Refusals are by participant, never by
  run id, so a refused writer's run id costs a later legitimate writer nothing.
* Every refusal is counted (``counters``); its text is to be logged only the first time for
  its writer and kind (undecodable, foreign, unfit: :attr:`Refusal.first`).

Without writer ids (``participant`` None: a middleware without RTPS GIDs) the graph says
nothing, and a description naming the node in its ``node`` field is followed when it is the
newest: nothing is bound then (docs/security.md).
"""
from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass, field

from rl_runtime.node_binding import Graph

# Participants whose latest description is kept while they wait to be followed.
MAX_CANDIDATES = 8
# Writers whose first refusal was logged; beyond this, refusals are counted only.
MAX_WARNED = 1024


@dataclass(frozen=True)
class Follow:
    """Follow this run now (``restarted``: another run was followed before)."""
    description: dict
    participant: bytes | None
    restarted: bool

    @property
    def run_id(self) -> int:
        return self.description['run_id']


@dataclass(frozen=True)
class Refusal:
    participant: bytes | None
    run_id: int
    text: str
    first: bool          # the first refusal of this writer and kind: log it (WARN)


@dataclass
class RunBinding:
    node: str                                     # the full name of the env node followed
    participant: bytes | None = None              # the followed run's publisher
    run_id: int | None = None                     # the followed run
    followed_before: bool = False
    counters: dict = field(default_factory=lambda: {'rejected_foreign': 0})
    # participant -> its latest description not followed (oldest first)
    candidates: OrderedDict = field(default_factory=OrderedDict)
    unfit: dict = field(default_factory=dict)     # participant -> its run the agent cannot serve
    left: OrderedDict = field(default_factory=OrderedDict)   # (participant, run) rebuilt away
    warned: set = field(default_factory=set)

    @property
    def bound(self) -> bool:
        return self.run_id is not None

    def on_description(self, description: dict, participant: bytes | None,
                       graph: Graph) -> Refusal | None:
        """Takes a decoded description (``run_id`` and ``node`` checked by the contract)."""
        run_id = description['run_id']
        rebuilt = False
        if participant is not None and (participant, run_id) in self.left:
            return self._refuse(participant, run_id, f'run {run_id} is one its env node left '
                                                     f'when it was rebuilt')
        if self.bound and participant == self.participant:
            if run_id == self.run_id:
                return None          # its own again (a new reader gets it anew)
            if participant is not None:   # the env rebuilt itself (cleanup, configure)
                self.left[(participant, self.run_id)] = None
                while len(self.left) > MAX_CANDIDATES:
                    self.left.popitem(last=False)
                self.participant = self.run_id = None
                rebuilt = True
        if participant is None:
            if description.get('node') != self.node:
                return self._refuse(None, run_id, f'run {run_id} names node '
                                                  f'{description.get("node")}, not {self.node}')
        elif participant in graph.others and participant not in graph.named:
            return self._refuse(participant, run_id, self._not_named(run_id))
        if self.unfit.get(participant) == run_id:
            return self._refuse(participant, run_id, None)   # said so when it was found unfit
        if self._owner(run_id, graph) not in (None, participant):
            return self._refuse(participant, run_id, f'run {run_id} is a copy: another '
                                                     f'participant published it first')
        self.candidates.pop(participant, None)
        self.candidates[participant] = description
        if rebuilt:       # before any other env of that name waiting: it was the one followed
            self.candidates.move_to_end(participant, last=False)
        while len(self.candidates) > MAX_CANDIDATES:   # the oldest the graph does not name
            self.candidates.pop(next((p for p in self.candidates if p not in graph.named),
                                     next(iter(self.candidates))))
        return None

    def refused_unread(self, participant: bytes | None, graph: Graph) -> bool:
        """Whether a description of ``participant`` is refused before it is even decoded: the
        graph shows the writer as another node, and its first refusal was logged already (so
        a flood costs a look-up per message). Counted when so."""
        if participant is None or participant not in graph.others \
                or participant in graph.named or (participant, 'foreign') not in self.warned:
            return False
        self.counters['rejected_foreign'] += 1
        return True

    def next(self, graph: Graph) -> tuple[Follow | None, list[Refusal]]:
        """What to do now (after a description, and whenever the graph was looked at): the run
        to follow, if the one followed has left the graph (or none is) and a named participant
        waits; and the refusals of waiting descriptions whose writer the graph now shows to be
        another node."""
        refusals = []
        for participant in [p for p in self.candidates if p is not None
                            and p in graph.others and p not in graph.named]:
            run_id = self.candidates.pop(participant)['run_id']
            refusals.append(self._refuse(participant, run_id, self._not_named(run_id)))
        if self.participant is not None and self.participant in graph.named:
            return None, refusals               # the env followed is still there
        for participant, description in self.candidates.items():
            if participant is None or participant in graph.named:
                return Follow(description, participant, self.followed_before), refusals
        return None, refusals

    def _owner(self, run_id: int, graph: Graph) -> bytes | None:
        """The participant a run belongs to: the one followed, or the first waiting one the
        graph shows as the named node. A copy that arrived first from a writer the graph does
        not know yet owns nothing, so it cannot lock out the original behind it."""
        if self.run_id == run_id:
            return self.participant
        return next((p for p, d in self.candidates.items() if d['run_id'] == run_id
                     and p is not None and p in graph.named), None)

    def followed(self, follow: Follow) -> None:
        """The adapter follows ``follow``'s run now."""
        self.participant, self.run_id = follow.participant, follow.run_id
        self.followed_before = True
        self.candidates.pop(follow.participant, None)
        for copier in [p for p, d in self.candidates.items() if d['run_id'] == follow.run_id]:
            del self.candidates[copier]      # a copy of it waiting: refused with its next one

    def cannot_follow(self, follow: Follow, why: str) -> Refusal:
        """The agent cannot serve that run (other spaces than it learned, a Box space, no
        model for a planner): refused until its participant announces another run."""
        self.candidates.pop(follow.participant, None)
        self.unfit[follow.participant] = follow.run_id
        if len(self.unfit) > MAX_CANDIDATES:
            self.unfit.pop(next(iter(self.unfit)))
        return self._refuse(follow.participant, follow.run_id,
                            f'run {follow.run_id} cannot be followed: {why}', 'unfit')

    def release(self) -> None:
        """The user's word: the run followed is left (its participant too, until it
        announces another run); the next named one waiting is followed."""
        if self.bound:
            self.unfit[self.participant] = self.run_id
        self.participant = self.run_id = None

    def refuse_undecodable(self, participant: bytes | None, reason: str,
                           why: str) -> Refusal:
        """A description that the contract refuses (counted ``rejected_<reason>``)."""
        self.counters[f'rejected_{reason}'] = self.counters.get(f'rejected_{reason}', 0) + 1
        return Refusal(participant, -1, f'unusable description ({why})',
                       self._first(participant, reason))

    def _not_named(self, run_id: int) -> str:
        return (f'run {run_id} comes from a participant the graph does not show as '
                f'{self.node} (a replayed bag, another node); not following it')

    def _refuse(self, participant, run_id: int, text: str | None,
                kind: str = 'foreign') -> Refusal:
        self.counters['rejected_foreign'] += 1
        return Refusal(participant, run_id, text or '', text is not None
                       and self._first(participant, kind))

    def _first(self, participant, kind: str) -> bool:
        """Whether this is the writer's first refusal of this kind (the one to log)."""
        if (participant, kind) in self.warned or len(self.warned) >= MAX_WARNED:
            return False
        self.warned.add((participant, kind))
        return True
