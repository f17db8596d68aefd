"""The deep learners on observation vectors: exact gradients against finite differences,
replay and target updates, GAE by hand, Box actions, seeded exactness and checkpoints."""
import numpy as np
import pytest

from rl_agent_node.dqn import DQN, DQNConfig
from rl_agent_node.mlp import MLP, Adam, RunningMeanStd, orthogonal
from rl_agent_node.ppo import A2C, PPO, A2CConfig, PPOConfig
from rl_agent_node.td3 import TD3, TD3Config
from rl_core.batches import Transitions
from rl_core.checkpoint import CheckpointError

OBS = 3


def numeric_gradient(loss, params, h=1e-6):
    """Central differences of ``loss(params)`` in every parameter."""
    grads = {}
    for name, array in params.items():
        grads[name] = np.zeros_like(array)
        for index in np.ndindex(array.shape):
            moved = {k: v.copy() for k, v in params.items()}
            moved[name][index] += h
            up = loss(moved)
            moved[name][index] -= 2 * h
            grads[name][index] = (up - loss(moved)) / (2 * h)
    return grads


def assert_gradients_match(grads, expected):
    assert set(grads) == set(expected)
    for name in expected:
        assert np.allclose(grads[name], expected[name], atol=1e-6, rtol=1e-4), name


def transitions(rng, n, actions, rows=None, obs=OBS):
    """A batch of random transitions (``actions``: an int, or a Box dimension as a tuple)."""
    action = (rng.integers(actions, size=n) if isinstance(actions, int)
              else rng.normal(size=(n,) + actions))
    return Transitions(np.arange(n) if rows is None else np.asarray(rows),
                       rng.normal(size=(n, obs)), action, rng.normal(size=n),
                       rng.normal(size=(n, obs)), rng.random(n) < 0.2, rng.random(n) < 0.1)


# --- the MLP, Adam, the normaliser --------------------------------------------------------------

@pytest.mark.parametrize('activation', ['tanh', 'relu'])
def test_mlp_backward_matches_finite_differences(activation):
    net = MLP((OBS, 5, 4, 2), activation)
    rng = np.random.default_rng(1)
    params = net.init(rng)
    params = {k: v + rng.normal(scale=0.3, size=v.shape) for k, v in params.items()}
    x, weights = rng.normal(size=(7, OBS)), rng.normal(size=(7, 2))
    out, activity = net.forward(params, x)
    grads = net.backward(params, activity, weights)
    assert_gradients_match(grads, numeric_gradient(
        lambda p: float(np.sum(net.forward(p, x)[0] * weights)), params))


def test_orthogonal_initialisation_has_orthonormal_columns_times_gain():
    w = orthogonal(np.random.default_rng(0), (6, 3), 2.0)
    assert np.allclose(w.T @ w, 4.0 * np.eye(3))
    w = orthogonal(np.random.default_rng(0), (3, 6), 1.0)
    assert np.allclose(w @ w.T, np.eye(3))


def test_adam_two_steps_by_hand():
    params = {'w': np.array([1.0, -2.0])}
    adam = Adam({'w': (2,)}, 0.1, eps=0.0)
    g1, g2 = np.array([0.5, -1.0]), np.array([1.0, 2.0])
    adam.step(params, {'w': g1})
    assert np.allclose(params['w'], [1.0 - 0.1, -2.0 + 0.1])     # the first step is lr * sign
    adam.step(params, {'w': g2})
    m = (0.9 * 0.1 * g1 + 0.1 * g2) / (1 - 0.9 ** 2)
    v = (0.999 * 0.001 * g1 ** 2 + 0.001 * g2 ** 2) / (1 - 0.999 ** 2)
    assert np.allclose(params['w'], np.array([0.9, -1.9]) - 0.1 * m / np.sqrt(v))


def test_running_mean_std_merges_batches_exactly():
    data = np.random.default_rng(2).normal(3.0, 2.0, size=(50, 2))
    stats = RunningMeanStd((2,))
    for chunk in (data[:7], data[7:8], data[8:]):
        stats.update(chunk)
    assert stats.count == 50
    assert np.allclose(stats.mean, data.mean(axis=0))
    assert np.allclose(stats.var, data.var(axis=0))


# --- DQN ------------------------------------------------------------------------------------------

def test_dqn_huber_loss_gradient_matches_finite_differences():
    dqn = DQN(DQNConfig(hidden_units=5, huber_delta=0.5), OBS, 3, seed=3)
    rng = np.random.default_rng(4)
    states, actions = rng.normal(size=(9, OBS)), rng.integers(3, size=9)
    # Random biases too: at zero biases a sample whose first layer is all dead sits on the
    # second ReLU's kink, where a finite difference is no derivative.
    dqn.params = {k: v + rng.normal(scale=0.3, size=v.shape) for k, v in dqn.params.items()}
    targets = rng.normal(scale=2.0, size=9)       # errors on both sides of delta
    errors = dqn.q_values(states)[np.arange(9), actions] - targets
    assert (np.abs(errors) > 0.5).any() and (np.abs(errors) < 0.5).any()
    _, grads = dqn.loss_and_gradients(states, actions, targets)
    assert_gradients_match(grads, numeric_gradient(
        lambda p: dqn.loss_and_gradients(states, actions, targets, p)[0], dqn.params))


@pytest.mark.parametrize('double', [False, True])
def test_dqn_targets_by_hand(double):
    dqn = DQN(DQNConfig(double_dqn=double, discount=0.9), OBS, 3, seed=5)
    dqn.target = {k: v + 0.5 * np.random.default_rng(6).normal(size=v.shape)
                  for k, v in dqn.params.items()}
    next_states = np.random.default_rng(7).normal(size=(4, OBS))
    online, target = dqn.q_values(next_states), dqn.q_values(next_states, target=True)
    chooser = online if double else target
    bootstrap = target[np.arange(4), chooser.argmax(axis=1)]
    terminated = np.array([False, True, False, False])
    expected = np.array([1.0, 2.0, 3.0, 4.0]) + np.where(terminated, 0.0, 0.9 * bootstrap)
    assert np.allclose(dqn.targets([1.0, 2.0, 3.0, 4.0], next_states, terminated), expected)
    if double:
        assert not np.array_equal(online.argmax(axis=1), target.argmax(axis=1))


@pytest.mark.parametrize('tau', [1.0, 0.25])
def test_dqn_target_network_hard_copy_or_polyak(tau):
    """One gradient step per transition: the target moves after every 2nd step, to
    tau * the network + (1 - tau) * itself (tau = 1: a copy)."""
    config = DQNConfig(batch_size=1, learning_starts=0, train_every=1, target_update_every=2,
                       target_tau=tau)
    dqn = DQN(config, OBS, 2, seed=8)
    expected = {k: v.copy() for k, v in dqn.target.items()}
    batch = transitions(np.random.default_rng(9), 4, 2)
    for i in range(4):
        dqn.learn(batch.select(slice(i, i + 1)))
        assert dqn.updates == i + 1
        if i % 2:
            expected = {k: tau * dqn.params[k] + (1 - tau) * expected[k] for k in expected}
        for name in expected:
            assert np.allclose(dqn.target[name], expected[name]), name
    assert not np.allclose(dqn.target['q.w0'], dqn.params['q.w0']) or tau == 1.0


def test_dqn_epsilon_falls_linearly_over_transitions():
    dqn = DQN(DQNConfig(epsilon=1.0, epsilon_min=0.1, exploration_steps=10,
                        learning_starts=100), OBS, 2, seed=0)
    rng = np.random.default_rng(0)
    assert dqn.epsilon == 1.0
    dqn.learn(transitions(rng, 5, 2))
    assert dqn.epsilon == pytest.approx(0.55)
    dqn.learn(transitions(rng, 8, 2))
    assert dqn.epsilon == pytest.approx(0.1)


def test_dqn_learns_every_train_every_transitions_after_learning_starts():
    dqn = DQN(DQNConfig(batch_size=2, learning_starts=6, train_every=4, gradient_steps=3),
              OBS, 2, seed=0)
    rng = np.random.default_rng(0)
    dqn.learn(transitions(rng, 4, 2))
    assert dqn.updates == 0                      # 4 < learning_starts
    dqn.learn(transitions(rng, 4, 2))
    assert dqn.updates == 3                      # 8 crosses one multiple of 4
    dqn.learn(transitions(rng, 8, 2))
    assert dqn.updates == 9                      # 16 crosses two more


def test_dqn_step_size_anneals_linearly_to_zero_over_transitions():
    config = DQNConfig(batch_size=2, learning_starts=0, train_every=1, anneal_steps=8,
                       learning_rate=0.01)
    dqn = DQN(config, OBS, 2, seed=0)
    rng = np.random.default_rng(0)
    steps = []
    original = dqn.optimizer.step
    dqn.optimizer.step = lambda params, grads, lr=None: (steps.append(lr),
                                                         original(params, grads, lr))
    dqn.learn(transitions(rng, 2, 2))           # 2 transitions, then 2 gradient steps
    assert steps == pytest.approx([0.01 * 0.75] * 2)
    dqn.learn(transitions(rng, 6, 2))           # 8: the step size is 0
    before = {k: v.copy() for k, v in dqn.params.items()}
    assert steps[2:] == [0.0] * 6
    dqn.learn(transitions(rng, 2, 2))
    assert all(np.array_equal(dqn.params[k], before[k]) for k in before)


def test_dqn_replay_keeps_the_newest_transitions():
    dqn = DQN(DQNConfig(buffer_size=5, learning_starts=100), OBS, 2, seed=0)
    batch = transitions(np.random.default_rng(0), 7, 2)
    dqn.learn(batch)
    assert dqn.replay.size == 5
    kept = sorted(dqn.replay.columns['reward'].tolist())
    assert kept == sorted(batch.rewards[2:].tolist())


def run_dqn(config, seed, batches, split=None, tmp_path=None):
    """A DQN fed ``batches`` (acting on each's states), optionally saved and reloaded into a
    fresh learner after ``split`` batches; returns the learner and its actions."""
    dqn = DQN(config, OBS, 2, seed=seed)
    acted = []
    for i, batch in enumerate(batches):
        if i == split:
            path = str(tmp_path / 'dqn.npz')
            dqn.save(path)
            dqn = DQN(config, OBS, 2, seed=seed + 1)
            dqn.load(path)
        acted.append(dqn.act(batch.rows, batch.states))
        dqn.learn(batch)
    return dqn, np.concatenate(acted)


DQN_SMALL = DQNConfig(hidden_units=8, batch_size=4, learning_starts=4, train_every=2,
                      target_update_every=3, buffer_size=20, normalize_observations=True,
                      exploration_steps=30)


def test_dqn_seeded_runs_are_equal_and_a_checkpoint_resumes_exactly(tmp_path):
    rng = np.random.default_rng(10)
    batches = [transitions(rng, 3, 2) for _ in range(12)]
    a, acted_a = run_dqn(DQN_SMALL, 1, batches)
    b, acted_b = run_dqn(DQN_SMALL, 1, batches, split=6, tmp_path=tmp_path)
    assert np.array_equal(acted_a, acted_b)
    for name in a.params:
        assert np.array_equal(a.params[name], b.params[name])
        assert np.array_equal(a.target[name], b.target[name])
    c, _ = run_dqn(DQN_SMALL, 2, batches)
    assert not np.array_equal(a.params['q.w0'], c.params['q.w0'])


def test_dqn_checkpoint_of_another_layout_is_refused(tmp_path):
    path = str(tmp_path / 'dqn.npz')
    DQN(DQN_SMALL, OBS, 2, seed=0).save(path)
    other = DQN(DQN_SMALL.replace(hidden_units=9), OBS, 2, seed=0)
    before = {k: v.copy() for k, v in other.params.items()}
    with pytest.raises(CheckpointError, match='q.w0 has shape'):
        other.load(path)
    with pytest.raises(CheckpointError, match='saved for 3 observations'):
        DQN(DQN_SMALL, 4, 2, seed=0).load(path)
    assert all(np.array_equal(before[k], other.params[k]) for k in before)


# --- PPO and A2C ----------------------------------------------------------------------------------

def moved_policy(ppo, scale=0.3, seed=11):
    rng = np.random.default_rng(seed)
    return {k: v + rng.normal(scale=scale, size=v.shape) for k, v in ppo.params.items()}


@pytest.mark.parametrize('actions', [3, (2,)], ids=['categorical', 'gaussian'])
def test_ppo_loss_gradient_matches_finite_differences(actions):
    box = isinstance(actions, tuple)
    config = PPOConfig(hidden_units=6, entropy_coef=0.05, value_coef=0.7, clip_range=0.2)
    ppo = PPO(config, OBS, (-np.ones(2), np.ones(2)) if box else actions, seed=12)
    rng = np.random.default_rng(13)
    batch = transitions(rng, 16, actions)
    x = batch.states
    old = ppo.log_prob(x, batch.actions)
    params = moved_policy(ppo, 0.1 if box else 0.3)   # ratios inside and outside the clip
    ratio = np.exp(ppo.log_prob(x, batch.actions, params) - old)
    assert (np.abs(ratio - 1) > 0.3).any() and (np.abs(ratio - 1) < 0.1).any()
    advantages, returns = rng.normal(size=16), rng.normal(size=16)
    _, grads, _ = ppo.loss_and_gradients(x, batch.actions, old, advantages, returns, params)
    assert_gradients_match(grads, numeric_gradient(
        lambda p: ppo.loss_and_gradients(x, batch.actions, old, advantages, returns, p)[0],
        params))


def test_at_the_rollouts_own_parameters_the_surrogate_gradient_is_the_policy_gradient():
    """Why ``a2c`` is PPO with one step a rollout: the clip never acts at rho = 1."""
    ppo = PPO(PPOConfig(hidden_units=6, value_coef=0.0, clip_range=0.01), OBS, 3, seed=14)
    batch = transitions(np.random.default_rng(15), 10, 3)
    advantages = np.random.default_rng(16).normal(size=10)
    old = ppo.log_prob(batch.states, batch.actions)
    _, grads, _ = ppo.loss_and_gradients(batch.states, batch.actions, old, advantages,
                                         np.zeros(10))
    expected = numeric_gradient(
        lambda p: -float(np.mean(advantages * ppo.log_prob(batch.states, batch.actions, p))),
        ppo.params)
    assert_gradients_match({k: v for k, v in grads.items() if k.startswith('policy.')},
                           {k: v for k, v in expected.items() if k.startswith('policy.')})


def test_gae_by_hand_over_two_interleaved_rows():
    ppo = PPO(PPOConfig(discount=0.5, gae_lambda=0.5), OBS, 2, seed=0)
    rows = np.array([0, 1, 0, 1, 0, 1])
    rewards = np.array([1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
    values = np.array([0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
    ahead = np.array([1.0, 1.0, 1.0, 1.0, 1.0, 1.0])
    terminated = np.array([False, False, True, False, False, False])
    truncated = np.array([False, True, False, False, False, False])
    adv = ppo.advantages(rows, rewards, values, ahead, terminated, truncated)
    delta = rewards + 0.5 * np.where(terminated, 0.0, ahead) - values
    # Row 0: steps 0, 2 (terminated), 4; row 1: steps 1 (truncated), 3, 5.
    expected = np.empty(6)
    expected[4], expected[2] = delta[4], delta[2]
    expected[0] = delta[0] + 0.25 * expected[2]
    expected[5] = delta[5]
    expected[3] = delta[3] + 0.25 * expected[5]
    expected[1] = delta[1]
    assert np.allclose(adv, expected)
    assert delta[1] == pytest.approx(2.0 + 0.5 - 0.2)        # truncation keeps V(s')
    assert delta[2] == pytest.approx(3.0 - 0.3)              # termination drops it


def test_ppo_updates_after_n_steps_of_every_row_with_minibatch_epochs():
    ppo = PPO(PPOConfig(n_steps=3, n_epochs=4, batch_size=2, hidden_units=4), OBS, 2, seed=0)
    rng = np.random.default_rng(1)
    for _ in range(2):
        ppo.learn(transitions(rng, 2, 2))
    assert ppo.updates == 0
    ppo.learn(transitions(rng, 2, 2))
    assert ppo.updates == 4 * 3                   # 6 transitions in minibatches of 2, 4 times
    assert ppo.last_stats['clip_fraction'] >= 0.0


def test_box_actions_are_clipped_for_the_env_and_learned_unclipped():
    low, high = np.array([-0.1, -2.0]), np.array([0.1, 2.0])
    ppo = PPO(PPOConfig(log_std_init=1.0, n_steps=1, n_epochs=1, batch_size=0), OBS,
              (low, high), seed=3)
    states = np.random.default_rng(4).normal(size=(20, OBS))
    sent = ppo.act(np.arange(20), states)
    assert sent.shape == (20, 2) and np.all(sent >= low) and np.all(sent <= high)
    raw = np.array([ppo._last_sample[r] for r in range(20)])
    assert np.array_equal(np.clip(raw, low, high), sent) and not np.array_equal(raw, sent)
    greedy = ppo.act(np.arange(20), states, explore=False)
    assert np.all(greedy >= low) and np.all(greedy <= high)
    ppo.learn(Transitions(np.arange(20), states, sent, np.ones(20), states,
                          np.zeros(20, bool), np.zeros(20, bool)))
    twin = PPO(ppo.config, OBS, (low, high), seed=3)
    twin.act(np.arange(20), states)
    twin._last_sample.clear()
    twin.learn(Transitions(np.arange(20), states, raw, np.ones(20), states,
                           np.zeros(20, bool), np.zeros(20, bool)))
    assert ppo.updates == twin.updates == 1
    assert all(np.array_equal(ppo.params[k], twin.params[k]) for k in ppo.params)


def test_a2c_takes_one_gradient_step_per_rollout():
    a2c = A2C(A2CConfig(n_steps=2, hidden_units=4), OBS, 2, seed=0)
    rng = np.random.default_rng(0)
    for _ in range(4):
        a2c.learn(transitions(rng, 3, 2))
    assert a2c.updates == 2 and a2c.kind == 'a2c'


def run_ppo(config, actions, seed, batches, split=None, tmp_path=None):
    ppo = PPO(config, OBS, actions, seed=seed)
    acted = []
    for i, batch in enumerate(batches):
        if i == split:
            path = str(tmp_path / 'ppo.npz')
            ppo.save(path)
            ppo = PPO(config, OBS, actions, seed=seed + 1)
            ppo.load(path)
        action = ppo.act(batch.rows, batch.states)
        acted.append(action)
        ppo.learn(Transitions(batch.rows, batch.states, action, batch.rewards,
                              batch.next_states, batch.terminated, batch.truncated))
    return ppo, np.concatenate(acted)


@pytest.mark.parametrize('actions', [2, (-np.ones(2), np.ones(2))], ids=['discrete', 'box'])
def test_ppo_seeded_runs_are_equal_and_a_checkpoint_between_updates_resumes(tmp_path, actions):
    config = PPOConfig(n_steps=2, n_epochs=2, batch_size=3, hidden_units=5,
                       normalize_observations=True, entropy_coef=0.01)
    rng = np.random.default_rng(17)
    batches = [transitions(rng, 3, 2) for _ in range(8)]
    a, acted_a = run_ppo(config, actions, 1, batches)
    b, acted_b = run_ppo(config, actions, 1, batches, split=4, tmp_path=tmp_path)
    assert np.array_equal(acted_a, acted_b)
    assert all(np.array_equal(a.params[k], b.params[k]) for k in a.params)
    assert a.updates == 4 * 2 * 2


def test_ppo_checkpoint_of_another_action_space_is_refused(tmp_path):
    path = str(tmp_path / 'ppo.npz')
    PPO(PPOConfig(), OBS, 2, seed=0).save(path)
    with pytest.raises(CheckpointError, match='Discrete actions'):
        PPO(PPOConfig(), OBS, (-np.ones(2), np.ones(2)), seed=0).load(path)
    with pytest.raises(CheckpointError, match='a ppo checkpoint, not a2c'):
        A2C(A2CConfig(), OBS, 2, seed=0).load(path)


# --- TD3 ------------------------------------------------------------------------------------------

BOUNDS = (np.array([-2.0, 0.0]), np.array([2.0, 1.0]))


def test_td3_critic_and_actor_gradients_match_finite_differences():
    td3 = TD3(TD3Config(hidden_units=5, activation='tanh'), OBS, BOUNDS, seed=20)
    rng = np.random.default_rng(21)
    x, u, y = rng.normal(size=(8, OBS)), rng.uniform(-1, 1, size=(8, 2)), rng.normal(size=8)
    params = {k: v + rng.normal(scale=0.3, size=v.shape) for k, v in td3.params.items()}
    _, grads = td3.critic_loss_and_gradients(x, u, y, params)
    critic = {k: v for k, v in params.items() if k.startswith('critic')}
    assert_gradients_match(grads, numeric_gradient(
        lambda p: td3.critic_loss_and_gradients(x, u, y, {**params, **p})[0], critic))
    _, grads = td3.actor_loss_and_gradients(x, params)
    actor = {k: v for k, v in params.items() if k.startswith('actor')}
    assert_gradients_match(grads, numeric_gradient(
        lambda p: td3.actor_loss_and_gradients(x, {**params, **p})[0], actor))


def test_td3_acts_inside_the_bounds_and_maps_them_to_the_unit_box():
    td3 = TD3(TD3Config(learning_starts=5, action_noise=5.0), OBS, BOUNDS, seed=22)
    states = np.random.default_rng(23).normal(size=(50, OBS))
    for _ in range(2):      # random before learning_starts, then noisy mu
        sent = td3.act(np.arange(50), states)
        assert np.all(sent >= BOUNDS[0]) and np.all(sent <= BOUNDS[1])
        td3.transitions = 10
    assert np.allclose(td3.to_env(td3.from_env(sent)), sent)
    assert np.allclose(td3.from_env(np.array([[-2.0, 1.0]])), [[-1.0, 1.0]])
    with pytest.raises(ValueError, match='finite bounds'):
        TD3(TD3Config(), OBS, (np.array([-np.inf]), np.array([1.0])))


def test_td3_delays_the_actor_and_a_checkpoint_resumes_exactly(tmp_path):
    config = TD3Config(hidden_units=6, batch_size=4, learning_starts=4, buffer_size=30,
                       policy_delay=2)
    rng = np.random.default_rng(24)
    batches = [transitions(rng, 3, (2,)) for _ in range(8)]

    def run(split=None):
        td3 = TD3(config, OBS, BOUNDS, seed=1)
        acted = []
        for i, batch in enumerate(batches):
            if i == split:
                td3.save(str(tmp_path / 'td3.npz'))
                td3 = TD3(config, OBS, BOUNDS, seed=2)
                td3.load(str(tmp_path / 'td3.npz'))
            action = td3.act(batch.rows, batch.states)
            acted.append(action)
            td3.learn(Transitions(batch.rows, batch.states, action, batch.rewards,
                                  batch.next_states, batch.terminated, batch.truncated))
        return td3, np.concatenate(acted)
    a, acted_a = run()
    b, acted_b = run(split=4)
    assert a.updates == 24 - 3 and a.actor_optimizer.steps == a.updates // 2
    assert np.array_equal(acted_a, acted_b)
    assert all(np.array_equal(a.params[k], b.params[k]) for k in a.params)
