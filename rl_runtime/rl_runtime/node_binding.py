"""Whose messages a reader takes: the writer participant the graph shows as a named node.

Anybody on the domain can publish on a run's topics, under any node name. A reader that
follows a named node (the agent its env: ``rl_agent_node.run_binding``; the run monitor the
agent and the env) takes each message with its writer's participant (the GUID prefix of the
writer's GID, ``writer_ids.participant``) and asks the graph which node that participant's
writers belong to (:func:`graph_of`, shared by both). The rule (pure, no ROS), which the run
binding applies to runs and :class:`NodeBinding` to a node's messages:

* only a participant the graph shows as the named node is taken; one it shows as another node
  (a rogue naming itself in what it sends, a replayed bag's player) is refused, and one whose
  node is not announced yet waits for the graph's word;
* of several participants of that node (a second process of the same name), the first one
  taken from is the one followed, until it has left the graph: silence is no reason to switch.
  The other's messages wait meanwhile (:data:`STANDBY`): it is a restarted node whose old
  process is still in the graph, or a rogue of the same name.

Without writer ids (``participant`` None: a middleware without RTPS GIDs) nothing is bound and
every message is taken (docs/security.md).
"""
from __future__ import annotations

from dataclasses import dataclass

from rl_msgs_py import contract
from rl_runtime.writer_ids import participant as participant_of

# The graph's name of a writer whose node has not been announced yet (rmw's graph cache learns
# endpoints from DDS discovery before it learns which node owns them).
UNKNOWN_NODE = '_NODE_NAME_UNKNOWN_'
# NodeBinding.take's word for a second participant of the named node while the one followed
# is still in the graph.
STANDBY = 'standby'


@dataclass(frozen=True)
class Graph:
    """What the graph shows of a topic's writers, by participant, for one named node."""
    named: frozenset = frozenset()    # participants with a writer of the named node
    others: frozenset = frozenset()   # ... of another node only (its name announced)

    def knows(self, participant) -> bool:
        return participant in self.named or participant in self.others


def graph_of(infos, node: str) -> Graph:
    """The :class:`Graph` for full node name ``node`` of a topic's publishers (rclpy's
    ``get_publishers_info_by_topic``); writers whose node is not announced are in neither."""
    named, others = set(), set()
    for info in infos:
        if info.node_name != UNKNOWN_NODE:
            full = contract.qualified(info.node_namespace, info.node_name)
            (named if full == node else others).add(participant_of(bytes(info.endpoint_gid)))
    return Graph(frozenset(named), frozenset(others))


@dataclass
class NodeBinding:
    """The messages of one named node (its full name): :meth:`take` says whether a message
    of ``participant`` is that node's (True), another writer's (False: counted in
    ``refused``), not known yet (None: look at the graph again, or refuse), or a second
    participant of the node while the one followed is in the graph (:data:`STANDBY`)."""
    node: str
    participant: bytes | None = None      # the named node's participant followed
    refused: int = 0

    def take(self, participant: bytes | None, graph: Graph) -> bool | None:
        if participant is None or participant == self.participant:
            return True
        if participant in graph.named and (self.participant is None
                                           or self.participant not in graph.named
                                           and self.participant not in graph.others):
            self.participant = participant     # the first, or the one followed has left
            return True
        if participant in graph.named:
            return STANDBY
        if not graph.knows(participant):
            return None
        self.refused += 1
        return False

    def refuse(self) -> None:
        """A message whose writer the graph still does not know: refused after all."""
        self.refused += 1
