"""The topics of a run as the contract defines them, with their types and QoS.

The recorder subscribes to these at start-up, before any node of the run exists, so that
nothing published at full speed right after discovery is missed (a recorder that waits to
discover a topic loses its first messages). Any other topic is found by discovery. A topic no
node of the run publishes (a FrozenLake run has no regret) gets no channel in the bag.
"""
from __future__ import annotations

from rl_msgs_py import contract

# relative topic name -> (type name, QoS profile of its publishers): the contract's own table.
RUN_TOPICS = contract.TOPICS
