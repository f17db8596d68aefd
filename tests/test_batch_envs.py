"""Several environments in one env node: one row each per message, learned by one agent."""


def test_three_envs_share_the_messages_and_the_agent(run_harness):
    run_harness.start_env(namespace='/batch', parameters={'num_envs': 3, 'seed': 10})
    run_harness.start_agent(namespace='/batch')
    monitor = run_harness.monitor('/batch')
    assert monitor.spin_until(lambda: len(monitor.training_episodes()) >= 60, 120)
    assert monitor.spin_until(lambda: monitor.description is not None, 10)
    assert monitor.description['num_envs'] == 3
    by_env = {}
    for e in monitor.training_episodes():
        by_env.setdefault(e['env_index'], []).append(e['episode_id'])
    assert set(by_env) == {0, 1, 2}
    # Each env numbers its own episodes 0, 1, 2, ... and none is lost or doubled.
    for ids in by_env.values():
        assert ids == list(range(len(ids)))
