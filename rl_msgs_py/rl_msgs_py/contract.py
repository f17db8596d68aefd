"""The names of the contract: topics, services, field layouts, headers, QoS.

Every name is relative, so ``--ros-args -r __ns:=/lab1`` moves a whole run into ``/lab1``.
Nothing else in the project spells a topic name or a QoS profile; README.md beside this package
documents each one, and a test keeps the two in agreement.
"""
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

# Bumped whenever a field, topic or meaning changes incompatibly; carried in the description.
# 2: one batch step is one message each way (same-step autoreset), every stream message carries
#    a header (run id, batch number; actions also the agent's id) in front of its rows.
# 3: any Gymnasium space (spaces.py): observation rows of any width, MultiDiscrete actions as
#    several integer columns on `action`, Box actions on `continuous_action`; the description
#    carries the env spec and both spaces in their JSON form. A run that needs none of it (a
#    Discrete observation and a Discrete action) is described as version 2, which it is, so a
#    v2 agent still follows it; readers read both. The `model` message carries the run id and
#    the start distribution (MODEL_HEADER_FIELDS), so a run with a model is a v3 run.
CONTRACT_VERSION = 3
READABLE_VERSIONS = (2, 3)
READABLE_VERSIONS_TEXT = ' and '.join(map(str, READABLE_VERSIONS))

# Env node -> agent.
TOPIC_STATE = 'state'
TOPIC_REWARD = 'reward'
TOPIC_DESCRIPTION = 'description'
TOPIC_DIAGNOSTICS = 'diagnostics'
# Latched, once: the exact transition model of a discrete env, for planners (model_codec.py).
TOPIC_MODEL = 'model'
SERVICE_RESET = 'reset'
# Of the agent node (std_srvs/Trigger): the user's word to leave the env runs it follows and
# follow the next run of the same env node (docs/security.md).
SERVICE_RELEASE_ENV = '~/release_env'
# Agent -> env node.
TOPIC_ACTION = 'action'
# Agent -> env node, for an env whose action space holds non-integers (a Box, or a Tuple/Dict
# with one): the same rows and header as `action`, in a Float64MultiArray. Such an env does
# not read `action`, and an Int64 action sent there is refused (counted, a WARN naming this
# topic), so a v2 agent facing it is told, not ignored.
TOPIC_CONTINUOUS_ACTION = 'continuous_action'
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
# The agent's diagnostics count the env steps of each mode: `<prefix>_steps` (action rows
# chosen in that mode) and `<prefix>_step_seconds` (the seconds spent stepping in it), by
# the agent's mode -> the keys' prefix.
STEPPING_KEYS = {'train': 'train', 'eval': 'evaluation'}
# Row k: the expected regret theta* - theta_a of the pull that led to step k, its running sum
# over the episode, and whether the pulled arm was an optimal one (0 or 1).
REGRET_FIELDS = HEADER_FIELDS + ('expected_regret', 'cumulative_regret', 'optimal')
# The per-step info topics an env may feed: topic -> fields (the header, then ``info`` keys).
STEP_INFO_FIELDS = {TOPIC_REGRET: REGRET_FIELDS}
# The model topic: one row per non-zero transition, after a header held in front of the rows
# (layout.data_offset counts it): MODEL_HEADER_FIELDS, then `starts` pairs (state,
# probability), the start distribution. A v2 model's header was MODEL_V2_HEADER_FIELDS (one
# start state, no run id); readers read both.
MODEL_AXIS = 'transition'
MODEL_FIELDS = ('state', 'action', 'next_state', 'probability', 'reward', 'terminal')
MODEL_HEADER_FIELDS = ('run_id', 'n_states', 'n_actions', 'starts')
MODEL_V2_HEADER_FIELDS = ('n_states', 'n_actions', 'start')

# The values in front of the rows of every stream message (layout.data_offset of them): which
# env run the rows belong to (a random whole number below 2**52, also in the description) and
# the sender's batch counter. An action also names the agent that sent it (its own random id).
# The run id binds an agent to the env it follows: rows of another run (a second env, a
# replayed bag, a stale process) are counted as foreign and ignored.
STREAM_HEADER_FIELDS = ('run_id', 'batch')
ACTION_HEADER_FIELDS = ('run_id', 'batch', 'agent_id')
RUN_ID_BITS = 52

# The most a description (and an env's model) may declare, by default: a reader checks every
# field against these before it allocates anything for it (codec.DescriptionLimits; the agent
# node's max_num_envs, max_states, max_actions and max_table_entries parameters override them).
# MAX_NUM_ENVS and MAX_ACTIONS are the env node's and the bandit's own bounds; a table (a
# Q-table, per-row arm estimates, a model's dense states x actions x states cube) holds at most
# MAX_TABLE_ENTRIES values.
MAX_NUM_ENVS = 65536
MAX_STATES = 2 ** 20
MAX_ACTIONS = 100_000
MAX_TABLE_ENTRIES = 2 ** 24
# A description longer than this is not parsed; names in it are at most MAX_NAME characters.
MAX_DESCRIPTION_BYTES = 1 << 20
MAX_NAME = 256

# Rejection reasons counted on diagnostics as rejected_<reason>.
from rl_msgs_py.errors import MALFORMED, OUT_OF_RANGE  # noqa: E402  (whole message, row)
STALE = 'stale'                # ids of no step the receiver awaits (row)
DUPLICATE = 'duplicate'        # the ids of the step the env has just applied (row)
FOREIGN = 'foreign'            # another run's or another agent's message (whole message)
REJECTION_REASONS = (MALFORMED, OUT_OF_RANGE, STALE, DUPLICATE, FOREIGN)


def qualified(namespace: str, name: str) -> str:
    """``name`` under ``namespace``: ``/lab1`` and ``state`` give ``/lab1/state``; the root
    namespace (``/`` or empty) gives ``/state``."""
    return f'{namespace.rstrip("/")}/{name}'


def action_fields(action_size: int) -> tuple[str, ...]:
    """Field names of an action row; a one-value action is one column called ``action``."""
    if action_size == 1:
        return ACTION_FIELDS
    return HEADER_FIELDS + tuple(f'action_{i}' for i in range(action_size))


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
# What the lock-step nodes' own stream readers keep (the env's `action`, the agent's `state` and
# `reward`): they take every message as it comes, and at most one message per lane and topic
# is in flight (a few more with republishes), so a shallow queue loses nothing in a run, and it
# bounds what a flood of garbage costs them: a valid message waits behind at most this many,
# and the middleware grows each slot to the largest message seen (1.6 MB garbage messages grew
# a depth-1000 reader to 1.6 GB). A message pushed out is republished like a lost one. The
# writers keep STREAM_QOS's depth for slower readers (a recorder).
STREAM_READER_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=100,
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

# What a reader of latched topics that several writers may share keeps (the agent's
# `description` and `model`): on discovery every writer's latched message arrives at once, and
# at depth 1 a replayed bag's description pushed the env's out before it was taken (latched
# messages are not sent again).
LATCHED_READER_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=100,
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

# Q-table snapshots (q_table, action_counts): latched, with room for the snapshots published
# back to back (a periodic one and the one at a mode switch), so an observer that spins slowly
# and a recorder still get them all; a late subscriber gets the last thousand.
SNAPSHOT_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1000,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)

# --- The live view (view_codec.py, docs/live_view.md): standard visualization messages that
# RViz and Foxglove draw as they are. Observers only: no node of the run subscribes to these.
# The frame of every view message: 1 m per map cell, x along a map row (left to right), y up the
# rows, so that the map's first row (Gymnasium's row 0) is drawn at the top.
FRAME_MAP = 'map'
# Env node -> observers, latched (LATCHED_QOS), once: the FrozenLake map as a
# nav_msgs/OccupancyGrid whose cells hold MAP_CELL_VALUES.
TOPIC_MAP = 'map'
# OccupancyGrid value of each map letter: frozen ice free (0), a hole occupied (100), the start
# and the goal two distinct shades in between (RViz and Foxglove draw 0..100 white to black).
MAP_CELL_VALUES = {'F': 0, 'S': 25, 'G': 50, 'H': 100}
# Env node -> observers: where the envs' agents stand, one visualization_msgs/MarkerArray for
# all envs (one sphere per occupied cell, so it stays small at 4096 envs), with VIEW_QOS and at
# most VIEW_MAX_RATE messages per second, off the lock-step path.
TOPIC_ENV_MARKERS = 'env_markers'
VIEW_MAX_RATE = 10.0
# Agent -> observers, latched (LATCHED_QOS), with every q_table: the greedy action of each cell
# as an arrow and V = max_a Q as coloured cells, one MarkerArray.
TOPIC_POLICY_MARKERS = 'policy_markers'
# Agent -> observers (bandits), latched (LATCHED_QOS), with every q_table: one bar per arm, its
# height the estimate, its label the pulls, one MarkerArray.
TOPIC_BANDIT_MARKERS = 'bandit_markers'
# Frequent view messages: reliable so RViz's and Foxglove's default (reliable) subscriptions
# match; keep last 1 and volatile, as a superseded position is worth nothing and such a writer
# never holds its publisher back.
VIEW_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

# --- A3C (a3c_codec.py): workers (agent nodes running a3c_worker) and one learner node.
# Worker -> learner: one gradient per message, a 1 x n layout ('gradient' x 'parameter') after
# a header of A3C_GRADIENT_HEADER_FIELDS: the version of the parameters it was computed
# against, the transitions it averages over and the worker's random id. Reliable and deep
# (STREAM_QOS), so a learner that falls behind for a moment loses none.
TOPIC_A3C_GRADIENTS = 'a3c_gradients'
A3C_GRADIENT_AXIS = 'gradient'
A3C_PARAMETER_AXIS = 'parameter'
A3C_GRADIENT_HEADER_FIELDS = ('version', 'transitions', 'worker_id')
# Learner -> workers, latched (LATCHED_QOS, depth 1: a worker reads the newest, a late one gets
# the current): the flat parameters, a 1 x n layout ('parameters' x 'parameter') after a
# header of A3C_PARAMETERS_HEADER_FIELDS: their version (one per applied gradient) and the
# learner's random id (a restarted learner is a new id, whatever its version).
TOPIC_A3C_PARAMETERS = 'a3c_parameters'
A3C_PARAMETERS_AXIS = 'parameters'
A3C_PARAMETERS_HEADER_FIELDS = ('version', 'learner_id')

# Every topic of a run: relative name -> (type, QoS of its publishers). README.md's topic table
# says the same (a test holds them equal); the recorder subscribes to these at start-up.
TOPICS = {
    TOPIC_STATE: ('std_msgs/msg/Float64MultiArray', STREAM_QOS),
    TOPIC_REWARD: ('std_msgs/msg/Float64MultiArray', STREAM_QOS),
    TOPIC_ACTION: ('std_msgs/msg/Int64MultiArray', STREAM_QOS),
    TOPIC_CONTINUOUS_ACTION: ('std_msgs/msg/Float64MultiArray', STREAM_QOS),
    TOPIC_DESCRIPTION: ('std_msgs/msg/String', LATCHED_QOS),
    TOPIC_MODEL: ('std_msgs/msg/Float64MultiArray', LATCHED_QOS),
    TOPIC_DIAGNOSTICS: ('diagnostic_msgs/msg/DiagnosticArray', MONITOR_QOS),
    TOPIC_EPISODE_STATS: ('std_msgs/msg/Float64MultiArray', STATS_QOS),
    TOPIC_Q_TABLE: ('std_msgs/msg/Float64MultiArray', SNAPSHOT_QOS),
    TOPIC_ACTION_COUNTS: ('std_msgs/msg/Int64MultiArray', SNAPSHOT_QOS),
    TOPIC_REGRET: ('std_msgs/msg/Float64MultiArray', STATS_QOS),
    TOPIC_ARM_VALUES: ('std_msgs/msg/Float64MultiArray', LATCHED_QOS),
    TOPIC_MAP: ('nav_msgs/msg/OccupancyGrid', LATCHED_QOS),
    TOPIC_ENV_MARKERS: ('visualization_msgs/msg/MarkerArray', VIEW_QOS),
    TOPIC_POLICY_MARKERS: ('visualization_msgs/msg/MarkerArray', LATCHED_QOS),
    TOPIC_BANDIT_MARKERS: ('visualization_msgs/msg/MarkerArray', LATCHED_QOS),
    TOPIC_A3C_GRADIENTS: ('std_msgs/msg/Float64MultiArray', STREAM_QOS),
    TOPIC_A3C_PARAMETERS: ('std_msgs/msg/Float64MultiArray', LATCHED_QOS),
}
# The QoS profiles by the names README.md gives them.
QOS_PROFILES = {'stream': STREAM_QOS, 'stream reader': STREAM_READER_QOS,
                'latched': LATCHED_QOS, 'latched reader': LATCHED_READER_QOS,
                'stats': STATS_QOS, 'monitor': MONITOR_QOS, 'snapshot': SNAPSHOT_QOS,
                'view': VIEW_QOS}
