"""Research command lines over the env and agent: Q-table vs Q-network comparison, the bandit testbed, planning."""
