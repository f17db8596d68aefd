"""The names of the contract: topics, services, field layouts, headers, QoS.

Every name is relative, so ``--ros-args -r __ns:=/lab1`` moves a whole run into ``/lab1``.
Nothing else in the project spells a topic name or a QoS profile; README.md beside this package
documents each one, and a test keeps the two in agreement.
"""
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

# Bumped whenever a field, topic or meaning changes incompatibly; carried in the description.
# 2: one batch step is one message each way (same-step autoreset), every stream message carries
#    a header (run id, batch number; actions also the agent's id) in front of its rows.
CONTRACT_VERSION = 2

# Env node -> agent.
TOPIC_STATE = 'state'
TOPIC_REWARD = 'reward'
TOPIC_DESCRIPTION = 'description'
TOPIC_DIAGNOSTICS = 'diagnostics'
# Latched, once: the exact transition model of a discrete env, for planners (model_codec.py).
TOPIC_MODEL = 'model'
SERVICE_RESET = 'reset'
# Agent -> env node.
TOPIC_ACTION = 'action'
# Agent -> observers.
TOPIC_EPISODE_STATS = 'episode_stats'
TOPIC_Q_TABLE = 'q_table'
TOPIC_ACTION_COUNTS = 'action_counts'
# Env node -> observers: per-step facts only the env knows, taken from its step ``info`` (a
# bandit's true regret), with STATS_QOS. The agent never subscribes to these.
TOPIC_REGRET = 'regret'
# Env node -> observers (bandits): the arms' true values theta, one row per env, latched; sent at
# every episode start and, when the arms drift, again every ARM_VALUES_EVERY pulls. The agent
# never subscribes to it: it is what the agent learns.
TOPIC_ARM_VALUES = 'arm_values'
ARM_VALUES_EVERY = 100

# Row axis of every batched message: one row per environment (or per episode for stats).
ROW_AXIS_ENV = 'env'
ROW_AXIS_EPISODE = 'episode'
STATE_AXIS = 'state'
ACTION_AXIS = 'action'
ARM_AXIS = 'arm'

HEADER_FIELDS = ('env_index', 'episode_id', 'step_id')
REWARD_FIELDS = HEADER_FIELDS + ('reward', 'terminated', 'truncated')
ACTION_FIELDS = HEADER_FIELDS + ('action',)
EPISODE_STATS_FIELDS = (
    'env_index', 'episode_id', 'return', 'length', 'success_rate', 'evaluation', 'epsilon')
# Row k: the expected regret theta* - theta_a of the pull that led to step k, its running sum
# over the episode, and whether the pulled arm was an optimal one (0 or 1).
REGRET_FIELDS = HEADER_FIELDS + ('expected_regret', 'cumulative_regret', 'optimal')
# The per-step info topics an env may feed: topic -> fields (the header, then ``info`` keys).
STEP_INFO_FIELDS = {TOPIC_REGRET: REGRET_FIELDS}
# The model topic: one row per non-zero transition, after a header of MODEL_HEADER_FIELDS held
# in front of the rows (layout.data_offset counts it).
MODEL_AXIS = 'transition'
MODEL_FIELDS = ('state', 'action', 'next_state', 'probability', 'reward', 'terminal')
MODEL_HEADER_FIELDS = ('n_states', 'n_actions', 'start')

# The values in front of the rows of every stream message (layout.data_offset of them): which
# env run the rows belong to (a random whole number below 2**52, also in the description) and
# the sender's batch counter. An action also names the agent that sent it (its own random id).
# The run id binds an agent to the env it follows: rows of another run (a second env, a
# replayed bag, a stale process) are counted as foreign and ignored.
STREAM_HEADER_FIELDS = ('run_id', 'batch')
ACTION_HEADER_FIELDS = ('run_id', 'batch', 'agent_id')
RUN_ID_BITS = 52

# Rejection reasons counted on diagnostics as rejected_<reason>.
MALFORMED = 'malformed'        # off the layout (whole message)
OUT_OF_RANGE = 'out_of_range'  # a value outside its range (row)
STALE = 'stale'                # ids of no step the receiver awaits (row)
DUPLICATE = 'duplicate'        # the ids of the step the env has just applied (row)
FOREIGN = 'foreign'            # another run's or another agent's message (whole message)
REJECTION_REASONS = (MALFORMED, OUT_OF_RANGE, STALE, DUPLICATE, FOREIGN)


def state_fields(observation_size: int) -> tuple[str, ...]:
    """Field names of a state row; a scalar observation is one column called ``observation``."""
    if observation_size == 1:
        return HEADER_FIELDS + ('observation',)
    return HEADER_FIELDS + tuple(f'observation_{i}' for i in range(observation_size))


# The lock-step stream. Reliable so a step is never silently lost; a deep history so a burst
# of rogue messages on the action topic cannot push the one valid action out of the queue, and
# so a writer keeps every step a slow reliable subscriber has not acknowledged yet (a recorder
# starved of CPU for half a second at full speed is ~1000 steps behind; with depth 100 the
# writer dropped the oldest unacknowledged ones and the bag had holes).
STREAM_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1000,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

# Latched: a late subscriber (an agent started after the env, a recorder) still gets the last one.
LATCHED_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)

# Episode statistics: latched with a long history, so a monitor, plot or recorder that joins
# late (or whose discovery loses the race with a fast first episode) still sees every episode
# of the last thousand.
STATS_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1000,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)

# Diagnostics: reliable and volatile (a late observer waits for the next period: counters are
# cumulative, so nothing is lost by missing one), with a history deep enough for a slow reader.
MONITOR_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=100,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

# Q-table snapshots: latched, with room for the snapshots published back to back (a periodic
# one and the one at a mode switch), so an observer that spins slowly still gets them all.
SNAPSHOT_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1000,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
