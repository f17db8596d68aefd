"""The run binding's rules, case by case (rl_agent_node.run_binding: pure, no ROS)."""
from rl_agent_node.run_binding import MAX_CANDIDATES, Graph, RunBinding

NODE = '/lab/env_node'
ENV, ENV2, ROGUE, PLAYER = b'env-00000000', b'env-22222222', b'rogue-000000', b'player-00000'


def described(run_id, node=NODE):
    return {'run_id': run_id, 'node': node}


def graph(named=(), others=()):
    return Graph(frozenset(named), frozenset(others))


def offer(binding, run_id, participant, g, node=NODE):
    """A description arrives; returns (follow, refusals) after the adapter's next look, the
    run followed at once as the adapter does."""
    refusal = binding.on_description(described(run_id, node), participant, g)
    follow, refusals = binding.next(g)
    if follow is not None:
        binding.followed(follow)
    return follow, ([refusal] if refusal else []) + refusals


def bound_to_env():
    binding = RunBinding(NODE)
    follow, refusals = offer(binding, 1, ENV, graph([ENV]))
    assert follow.run_id == 1 and not follow.restarted and not refusals
    return binding


def test_the_named_nodes_run_is_followed_and_its_own_description_again_costs_nothing():
    binding = bound_to_env()
    assert offer(binding, 1, ENV, graph([ENV])) == (None, [])
    assert binding.counters['rejected_foreign'] == 0


def test_a_description_flood_from_a_self_named_node_with_new_run_ids_is_refused():
    """The issue's rogue_flood: each description names its writer's node and a new run id."""
    binding = bound_to_env()
    g = graph([ENV], [ROGUE])
    firsts = []
    for run_id in range(100, 10_100):
        follow, refusals = offer(binding, run_id, ROGUE, g, node='/lab/rogue_flood')
        assert follow is None and len(refusals) == 1
        firsts.append(refusals[0].first)
    assert firsts.count(True) == 1 and firsts[0]            # one WARN for the writer
    _, refusals = offer(binding, 7, PLAYER, graph([ENV], [PLAYER]))
    assert 'does not show as /lab/env_node' in refusals[0].text
    assert binding.counters['rejected_foreign'] == 10_001
    # once refused and logged, the adapter need not even decode the writer's descriptions
    assert binding.refused_unread(ROGUE, g) and not binding.refused_unread(ENV, g)
    assert not binding.refused_unread(b'new-00000000', graph([ENV], [b'new-00000000']))
    assert binding.counters['rejected_foreign'] == 10_002
    assert (binding.participant, binding.run_id) == (ENV, 1)
    assert len(binding.candidates) == 0                     # nothing kept of them


def test_a_second_env_node_of_the_same_name_never_takes_over_a_stalled_one():
    binding = bound_to_env()
    g = graph([ENV, ENV2])     # the real env stalled (still in the graph), a second one talks
    for run_id in (2, 3, 4):
        assert offer(binding, run_id, ENV2, g) == (None, [])
    assert (binding.participant, binding.run_id) == (ENV, 1)
    assert len(binding.candidates) == 1                     # its latest only, waiting


def test_a_description_copier_re_latching_the_real_run_id_is_refused_and_poisons_nothing():
    binding = bound_to_env()
    follow, refusals = offer(binding, 1, ROGUE, graph([ENV], [ROGUE]))
    assert follow is None and refusals[0].first
    # A copier posing as the env node too: the run is the first publisher's.
    follow, refusals = offer(binding, 1, ENV2, graph([ENV, ENV2]))
    assert follow is None and 'a copy' in refusals[0].text
    # The env is restarted (new participant, new run); the copiers copy its run at once.
    g = graph([ENV2, b'env-restarte'], [ROGUE])
    assert offer(binding, 5, b'env-restarte', g)[0].run_id == 5      # ENV left: followed
    assert offer(binding, 5, ROGUE, g)[0] is None
    assert (binding.participant, binding.run_id) == (b'env-restarte', 5)


def test_a_copy_that_arrives_before_the_original_locks_nothing_out():
    """The copier's participant found first (discovery order is not publication order): its
    copy waits, the env's original is not refused as a copy of it, and once the graph names
    the copier's node the env's run is followed."""
    binding = RunBinding(NODE)
    assert offer(binding, 1, ROGUE, graph()) == (None, [])          # nobody known yet
    follow, refusals = offer(binding, 1, ENV, graph([ENV]))
    assert follow.run_id == 1 and follow.participant == ENV and not refusals
    assert not binding.candidates                   # the copy waiting is dropped
    follow, refusals = offer(binding, 1, ROGUE, graph([ENV], [ROGUE]))
    assert follow is None and 'does not show as' in refusals[0].text
    # Posing as the env node as well, and found first: the graph cannot tell them apart,
    # and the first one it names is followed (the env's own, a moment later, waits).
    binding = RunBinding(NODE)
    assert offer(binding, 1, ENV2, graph()) == (None, [])
    follow, _ = offer(binding, 1, ENV, graph([ENV, ENV2]))
    assert follow.participant == ENV2
    follow, refusals = offer(binding, 1, ENV, graph([ENV, ENV2]))
    assert follow is None and 'a copy' in refusals[0].text


def test_a_refused_writers_run_id_does_not_poison_the_named_writer_that_publishes_it():
    binding = RunBinding(NODE)
    g = graph([ENV], [ROGUE])
    assert offer(binding, 9, ROGUE, g)[0] is None
    follow, refusals = offer(binding, 9, ENV, g)
    assert follow.run_id == 9 and follow.participant == ENV and not refusals


def test_a_restarted_env_is_followed_once_the_old_participant_has_left_the_graph():
    binding = bound_to_env()
    both = graph([ENV, ENV2])          # killed, but still in the graph until its lease ends
    assert offer(binding, 2, ENV2, both) == (None, [])
    follow, refusals = binding.next(graph([ENV2]))
    assert follow.run_id == 2 and follow.participant == ENV2 and follow.restarted
    binding.followed(follow)
    assert binding.next(graph([ENV2])) == (None, [])


def test_an_env_that_left_with_nobody_waiting_stays_followed_until_one_comes():
    binding = bound_to_env()
    assert binding.next(graph()) == (None, [])
    assert offer(binding, 3, ENV2, graph([ENV2]))[0].run_id == 3


def test_a_second_env_in_another_namespace_is_followed_by_its_own_binding_only():
    a, b = RunBinding('/a/env_node'), RunBinding('/b/env_node')
    env_a, env_b = b'env-a0000000', b'env-b0000000'
    assert offer(a, 1, env_a, graph([env_a]))[0].run_id == 1
    assert offer(b, 2, env_b, graph([env_b]))[0].run_id == 2
    # /b's env delivered on /a's topic (a remapping): not the node /a follows
    follow, refusals = offer(a, 2, env_b, graph([env_a], [env_b]), node='/b/env_node')
    assert follow is None and refusals[0].first and (a.participant, a.run_id) == (env_a, 1)


def test_a_replayed_bag_is_refused_even_when_it_comes_first_and_its_node_is_not_known_yet():
    binding = RunBinding(NODE)
    # The player's latched description arrives before the graph names its node: it waits.
    assert offer(binding, 7, PLAYER, graph()) == (None, [])
    follow, refusals = offer(binding, 1, ENV, graph([ENV], [PLAYER]))
    assert follow.run_id == 1
    assert [(r.run_id, r.first) for r in refusals] == [(7, True)]
    # Looping, it publishes its description again: counted, not logged again.
    follow, refusals = offer(binding, 7, PLAYER, graph([ENV], [PLAYER]))
    assert follow is None and [r.first for r in refusals] == [False]
    assert binding.counters['rejected_foreign'] == 2


def test_candidates_are_bounded_and_a_crowd_of_unknown_writers_cannot_push_out_the_env():
    binding = RunBinding(NODE)
    g = graph([ENV2])          # a second env node waits; the rest's nodes are not known yet
    binding.on_description(described(1), ENV2, g)
    for k in range(100):
        binding.on_description(described(k + 2), bytes([k]) * 12, g)
    assert len(binding.candidates) == MAX_CANDIDATES and ENV2 in binding.candidates


def test_a_run_the_agent_cannot_serve_is_refused_once_and_a_later_one_is_followed():
    binding = RunBinding(NODE)
    g = graph([ENV])
    assert binding.on_description(described(1), ENV, g) is None
    follow, _ = binding.next(g)
    refusal = binding.cannot_follow(follow, 'a Box observation space')
    assert refusal.first and 'Box' in refusal.text and not binding.bound
    follow, refusals = offer(binding, 1, ENV, g)          # its description again
    assert follow is None and not refusals[0].first
    assert offer(binding, 2, ENV2, graph([ENV, ENV2]))[0].run_id == 2


def test_the_users_release_follows_the_next_named_run():
    binding = bound_to_env()
    offer(binding, 2, ENV2, graph([ENV, ENV2]))
    binding.release()
    follow, _ = binding.next(graph([ENV, ENV2]))
    assert follow.participant == ENV2


def test_without_writer_ids_the_newest_description_naming_the_node_is_followed():
    binding = RunBinding(NODE)
    assert offer(binding, 1, None, graph())[0].run_id == 1
    assert offer(binding, 2, None, graph(), node='/lab/rogue')[0] is None
    assert offer(binding, 3, None, graph())[0].run_id == 3


def test_a_rebuilt_env_is_followed_in_its_process_and_its_old_run_is_not_taken_back():
    """A managed env's cleanup and configure: the participant followed announces a new run.
    It is followed at once, before a second env node of the same name waiting; a late
    description of the run it left is refused."""
    binding = bound_to_env()
    both = graph([ENV, ENV2])
    assert offer(binding, 5, ENV2, both) == (None, [])      # waits: ENV is still followed
    follow, refusals = offer(binding, 2, ENV, both)
    assert follow.run_id == 2 and follow.participant == ENV and follow.restarted
    assert not refusals and (binding.participant, binding.run_id) == (ENV, 2)
    follow, refusals = offer(binding, 1, ENV, both)
    assert follow is None and 'left when it was rebuilt' in refusals[0].text
    assert (binding.participant, binding.run_id) == (ENV, 2)
    follow, _ = offer(binding, 3, ENV, both)                # rebuilt once more
    assert follow.run_id == 3 and offer(binding, 2, ENV, both)[0] is None
