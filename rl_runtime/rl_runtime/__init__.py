"""The shared node runtime: parameters from configs, the node main loop with its hot path, launching node processes, and the run monitor."""
