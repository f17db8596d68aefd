"""The topics of a run as the contract defines them, with their types and QoS.

The recorder subscribes to these at start-up, before any node of the run exists, so that
nothing published at full speed right after discovery is missed (a recorder that waits to
discover a topic loses its first messages). Any other topic is found by discovery. A topic no
node of the run publishes (a FrozenLake run has no regret) gets no channel in the bag.
"""
from __future__ import annotations

from rl_msgs_py import contract

# relative topic name -> (type name, QoS profile of its publishers)
RUN_TOPICS = {
    contract.TOPIC_DESCRIPTION: ('std_msgs/msg/String', contract.LATCHED_QOS),
    contract.TOPIC_MODEL: ('std_msgs/msg/Float64MultiArray', contract.LATCHED_QOS),
    contract.TOPIC_STATE: ('std_msgs/msg/Float64MultiArray', contract.STREAM_QOS),
    contract.TOPIC_REWARD: ('std_msgs/msg/Float64MultiArray', contract.STREAM_QOS),
    contract.TOPIC_ACTION: ('std_msgs/msg/Int64MultiArray', contract.STREAM_QOS),
    contract.TOPIC_EPISODE_STATS: ('std_msgs/msg/Float64MultiArray', contract.STATS_QOS),
    contract.TOPIC_Q_TABLE: ('std_msgs/msg/Float64MultiArray', contract.LATCHED_QOS),
    contract.TOPIC_DIAGNOSTICS: ('diagnostic_msgs/msg/DiagnosticArray', contract.MONITOR_QOS),
    contract.TOPIC_ACTION_COUNTS: ('std_msgs/msg/Int64MultiArray', contract.LATCHED_QOS),
    # A bandit env's: its regret rows come at full stream speed from the first pull on.
    contract.TOPIC_REGRET: ('std_msgs/msg/Float64MultiArray', contract.STATS_QOS),
    contract.TOPIC_ARM_VALUES: ('std_msgs/msg/Float64MultiArray', contract.LATCHED_QOS),
}
