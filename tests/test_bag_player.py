"""Replaying the committed sample bag: same bytes in the same order, rate, pause/resume/step,
latched topics served to late subscribers."""
import json
import time
from pathlib import Path

import pytest
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosbags.highlevel import AnyReader
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64MultiArray, Int64MultiArray, String
from std_srvs.srv import Trigger

from rl_bag.launch import bag_command
from rl_runtime.launching import ros_arguments

SAMPLE = Path(__file__).resolve().parents[1] / 'bags' / 'sample'
NS = '/sample'
STREAM = {f'{NS}/state': Float64MultiArray, f'{NS}/reward': Float64MultiArray,
          f'{NS}/action': Int64MultiArray}
RELIABLE = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10000,
                      reliability=ReliabilityPolicy.RELIABLE)
LATCHED = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                     reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


def recorded(topics):
    """(topic, log time, bytes) in log-time order, read by rosbags."""
    with AnyReader([SAMPLE]) as reader:
        conns = [c for c in reader.connections if c.topic in topics]
        return [(c.topic, t, bytes(raw)) for c, t, raw in reader.messages(conns)]


class Listener(Node):

    def __init__(self, topics):
        super().__init__('bag_listener')
        self.got = []
        for topic, kind in topics.items():
            self.create_subscription(kind, topic, self._callback(topic), RELIABLE, raw=True)
        self.clients_by_name = {n: self.create_client(Trigger, f'/player/{n}')
                                for n in ('pause', 'resume', 'play_next', 'is_paused')}

    def _callback(self, topic):
        return lambda data: self.got.append((topic, time.monotonic(), bytes(data)))

    def spin_for(self, seconds):
        from rclpy.executors import SingleThreadedExecutor
        executor = SingleThreadedExecutor(context=self.context)
        executor.add_node(self)
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.02)
        executor.remove_node(self)

    def call(self, name):
        """The player's answer. A request sent before the server has matched this client's
        response reader can go unanswered (discovery is asymmetric: service_is_ready() is the
        client's view), so an unanswered request is sent again. That is only ever the first
        call of a test (is_paused, in wait_player_matched): by then both sides have matched."""
        client = self.clients_by_name[name]
        deadline = time.monotonic() + 30
        while not client.service_is_ready():
            assert time.monotonic() < deadline, f'no /player/{name} service'
            self.spin_for(0.05)
        while True:
            future = client.call_async(Trigger.Request())
            answer_by = time.monotonic() + 3.0
            while not future.done() and time.monotonic() < answer_by:
                self.spin_for(0.02)
            if future.done():
                return future.result()
            client.remove_pending_request(future)
            assert time.monotonic() < deadline, f'/player/{name} never answered'

    def wait_player_matched(self, topics):
        """Until the player's publishers see our subscriptions (discovery is asymmetric)."""
        deadline = time.monotonic() + 30
        while True:
            answer = json.loads(self.call('is_paused').message)
            if all(answer['matched'].get(t, 0) >= 1 for t in topics):
                return answer
            assert time.monotonic() < deadline, answer
            self.spin_for(0.05)


def start_player(harness, **parameters):
    return harness.launch.start('player', [*bag_command('play'), *ros_arguments(parameters={
        'bag': str(SAMPLE), 'start_paused': True, **parameters})])


@pytest.fixture
def listener_for(run_harness):
    run_harness.monitor('/unused')      # initialises rclpy in this process
    made = []

    def make(topics):
        made.append(Listener(topics))
        return made[-1]
    yield make
    for node in made:
        node.destroy_node()


def test_replay_is_byte_identical_in_order_and_never_ahead_of_rate_two(run_harness,
                                                                       listener_for):
    listener = listener_for(STREAM)
    player = start_player(run_harness, rate=2.0, topics=list(STREAM))
    listener.wait_player_matched(STREAM)
    assert listener.call('resume').success
    while player.poll() is None:
        listener.spin_for(0.2)
    assert player.poll() == 0, run_harness.log(player)

    expected = recorded(set(STREAM))
    # The player ended once this listener had acknowledged every message; under load the
    # listener takes them well after.
    deadline = time.monotonic() + 60
    while len(listener.got) < len(expected) and time.monotonic() < deadline:
        listener.spin_for(0.2)
    for topic in STREAM:
        want = [data for t, _, data in expected if t == topic]
        got = [data for t, _, data in listener.got if t == topic]
        assert got == want, f'{topic}: {len(got)} received, {len(want)} recorded'
    bag_span = (expected[-1][1] - expected[0][1]) / 1e9
    played_span = listener.got[-1][1] - listener.got[0][1]
    print(f'recorded span {bag_span:.3f} s, replayed at rate 2.0 in {played_span:.3f} s '
          f'(ratio {played_span / bag_span:.3f})')
    # No message goes out before its time at rate 2 (PlaybackClock's schedule, tested exactly in
    # rl_bag/test): the replay takes at least half the span, less what a late first delivery
    # takes off. How much longer it takes depends on the load, so it is printed, not asserted.
    assert played_span >= 0.5 * bag_span - 0.25


def test_pause_resume_play_next_and_latched_description_for_a_late_subscriber(
        run_harness, listener_for, tmp_path):
    state = f'{NS}/state'
    listener = listener_for({state: Float64MultiArray})
    # --qos-profile-overrides-path: state, recorded volatile, published transient local.
    overrides = tmp_path / 'qos.yaml'
    overrides.write_text(f'{state}:\n  durability: transient_local\n')
    clocks = []      # --clock: the replay's bag time, for nodes and viewers on use_sim_time
    listener.create_subscription(
        Clock, '/clock', lambda m: clocks.append(m.clock.sec * 10**9 + m.clock.nanosec),
        QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT))
    player = start_player(run_harness, topics=[state, f'{NS}/description'], linger=60.0,
                          clock=20.0, qos_profile_overrides_path=str(overrides))
    listener.wait_player_matched([state])
    offered = [i.qos_profile for i in listener.get_publishers_info_by_topic(state)]
    assert [(q.durability, q.reliability) for q in offered] == [
        (DurabilityPolicy.TRANSIENT_LOCAL, ReliabilityPolicy.RELIABLE)]
    listener.spin_for(1.0)
    assert listener.got == []                              # started paused
    assert listener.call('play_next').success
    listener.spin_for(1.0)
    first_state, first_time = [(d, t) for _, t, d in recorded({state})][0]
    # The first message in log time is the description; the next step brings the first state.
    assert listener.call('play_next').success
    listener.spin_for(1.0)
    assert [d for _, _, d in listener.got] == [first_state]
    assert clocks and clocks[-1] == first_time             # paused where the step went

    assert listener.call('resume').success
    listener.spin_for(1.5)
    assert listener.call('pause').success
    # Until every state the player published before the pause has arrived (under load the
    # listener takes them well after): the states among the first `played` messages it sent.
    in_order = [topic for topic, _, _ in recorded({state, f'{NS}/description'})]
    deadline = time.monotonic() + 60
    while True:
        played = json.loads(listener.call('is_paused').message)['played']
        if len(listener.got) == in_order[:played].count(state):
            break
        assert time.monotonic() < deadline, (played, len(listener.got))
        listener.spin_for(0.2)
    paused_count = len(listener.got)
    assert paused_count > 1
    listener.spin_for(1.0)
    assert len(listener.got) == paused_count                # nothing while paused
    assert json.loads(listener.call('is_paused').message)['played'] == played
    assert listener.call('is_paused').success
    assert listener.call('resume').success
    deadline = time.monotonic() + 60
    total = len(recorded({state}))
    while len(listener.got) < total and time.monotonic() < deadline:
        listener.spin_for(0.2)
    assert [d for _, _, d in listener.got] == [d for _, _, d in recorded({state})]
    assert clocks == sorted(clocks) and clocks[-1] > first_time   # it ran with the replay

    # Playback is over; a subscriber that only now appears still gets the description.
    late = listener_for({})
    latched = []
    late.create_subscription(String, f'{NS}/description',
                             lambda data: latched.append(bytes(data)), LATCHED, raw=True)
    deadline = time.monotonic() + 30
    while not latched and time.monotonic() < deadline:
        late.spin_for(0.1)
    assert latched == [d for _, _, d in recorded({f'{NS}/description'})]
    assert player.poll() is None                            # still lingering
