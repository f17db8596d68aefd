"""Pure building blocks shared by environments, algorithms and tools, with no ROS: validated configs, random streams, exact models, batches, checkpoints and the one rollout loop."""
