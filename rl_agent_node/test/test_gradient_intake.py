"""The A3C learner's gradient intake, case by case (no ROS)."""
import numpy as np

from rl_agent_node.gradient_intake import GradientIntake

A, B, C = b'a' * 12, b'b' * 12, b'c' * 12


def v(norm):
    return np.array([float(norm)])


def test_a_worker_is_its_participant_bound_to_its_first_worker_id():
    intake = GradientIntake()
    assert intake.admit(A, 1, v(1.0), 0.0) == (None, 1.0)
    assert intake.admit(A, 2, v(1.0), 0.1)[0] == 'worker'      # one process, one worker
    assert intake.admit(B, 1, v(1.0), 0.2)[0] == 'worker'      # a copy of A's worker id
    assert intake.admit(B, 3, v(1.0), 0.3) == (None, 1.0)
    assert intake.counters['rejected_worker'] == 2


def test_huge_gradients_weigh_what_a_typical_one_does():
    intake = GradientIntake(max_norm=1.0, norm_factor=1.0)
    for k in range(20):
        assert intake.admit(A, 1, v(0.5), k * 0.01) == (None, 1.0)
    refusal, scale = intake.admit(B, 2, v(462.0), 0.3)
    assert refusal is None and abs(462.0 * scale - 0.5) < 1e-12   # the median norm
    assert intake.admit(C, 3, v(5.0), 0.4)[1] <= 0.5 / 5.0 + 1e-12
    assert intake.counters['scaled_norm'] == 2
    alone = GradientIntake(max_norm=1.0)
    assert alone.admit(A, 1, v(462.0), 0.0) == (None, 1.0 / 462.0)   # never above the clip


def test_a_gradient_above_the_workers_clip_is_refused_and_its_worker_named_once():
    intake = GradientIntake(max_norm=1.0, refuse_above_clip=True)
    clipped = np.full(80, 1.0) * (1.0 / np.linalg.norm(np.full(80, 1.0)))   # as a worker sends
    assert intake.admit(A, 1, clipped, 0.0) == (None, 1.0)
    assert intake.admit(A, 1, v(0.3), 0.1) == (None, 1.0)
    assert intake.admit(B, 2, v(462.0), 0.2) == ('clip', 0.0) and intake.first_refusal
    assert intake.admit(B, 2, v(1.01), 0.3) == ('clip', 0.0) and not intake.first_refusal
    assert intake.admit(B, 2, v(1.0), 0.4) == (None, 1.0)     # at the clip: as a worker's
    assert intake.admit(C, 3, v(2.0), 0.5)[0] == 'clip' and intake.first_refusal
    assert intake.counters['rejected_clip'] == 3 and intake.counters['scaled_norm'] == 0
    scaling = GradientIntake(max_norm=1.0)                    # switched off: scaled instead
    assert scaling.admit(B, 2, v(462.0), 0.0) == (None, 1.0 / 462.0)
    assert scaling.counters['rejected_clip'] == 0


def test_a_worker_sending_faster_than_a_typical_one_is_refused_beyond_its_share():
    """(bounded once two workers have been active for a whole window)"""
    intake = GradientIntake(window=2.0, rate_factor=1.0, rate_slack=5)
    applied = {A: 0, B: 0, C: 0}
    for step in range(1200):                      # six seconds: A and B 20/s, C 200/s
        now = step * 0.005
        senders = [C] + ([A, B] if step % 10 == 0 else [])
        for who in senders:
            if intake.admit(who, who[0], v(1.0), now)[0] is None:
                applied[who] += 1
    assert applied[A] == applied[B] == 120
    assert applied[C] <= 400 + 2 * (40 + 5) + 2      # its first window, then two bounded
    assert intake.counters['rejected_rate'] > 600


def test_a_silent_worker_is_forgotten_and_its_id_free_again():
    intake = GradientIntake(forget_after=30.0, max_workers=1)
    assert intake.admit(A, 1, v(1.0), 0.0)[0] is None
    assert intake.admit(B, 2, v(1.0), 1.0)[0] == 'worker'       # max_workers
    assert intake.admit(B, 1, v(1.0), 40.0)[0] is None          # A gone: B may use id 1


def test_a_worker_pushing_one_way_all_the_time_is_held_to_a_typical_drift():
    """Four honest workers send noisy gradients, a poisoner the same one over and over, all at
    the same rate and norm: the poisoner's decayed sum reaches the bound and most of its
    gradients are refused, the honest ones' nearly all applied."""
    rng = np.random.default_rng(0)
    intake = GradientIntake(window=2.0, drift_factor=1.0, drift_tau=2.0)
    honest = [bytes([k]) * 12 for k in range(4)]
    poison = np.full(16, 0.25)
    applied = {who: 0 for who in honest + [C]}
    for step in range(400):                                   # 20 s at 20 gradients/s each
        now = step * 0.05
        for who in honest:
            g = rng.normal(size=16)
            if intake.admit(who, who[0], g / np.linalg.norm(g), now)[0] is None:
                applied[who] += 1
        if intake.admit(C, 99, poison, now)[0] is None:
            applied[C] += 1
    print({k[0]: n for k, n in applied.items()})
    assert all(applied[who] >= 360 for who in honest), applied
    assert applied[C] < 100 and intake.counters['rejected_drift'] > 300, applied
