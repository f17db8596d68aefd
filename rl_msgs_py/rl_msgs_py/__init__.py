"""The message contract shared by the RL env and agent nodes: topic names, QoS profiles and conversions onto standard common_interfaces types."""
