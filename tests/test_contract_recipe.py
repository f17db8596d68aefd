"""The contract's recipe for an agent of your own (rl_msgs_py/README.md, "Writing your own
agent"), run as written: the README's own text is executed, wired to rclpy with the
subscriptions the doc names, against the env node at 16 envs. Every transition and every
episode end the env made is learned once, and every answer is one message of 16 rows, so the
env steps all its envs in every batch. And every diagnostics and description key the nodes
publish is defined in the contract's tables."""
import json
import os
import re

from std_msgs.msg import Float64MultiArray, Int64MultiArray, String

from rl_msgs_py import contract

ROOT = os.path.join(os.path.dirname(__file__), '..')
README = os.path.join(ROOT, 'rl_msgs_py', 'README.md')
EXAMPLE = os.path.join(ROOT, 'examples', 'minimal_agent.py')
NUM_ENVS, ENDS = 16, 300
ENV_STATUS, AGENT_STATUS = 'env_node: action input', 'agent_node: env input'


def recipe_text() -> str:
    text = open(README, encoding='utf-8').read()
    return re.search(r'<!-- recipe -->\n```python\n(.*?)```\n<!-- /recipe -->', text,
                     re.S).group(1)


def test_the_minimal_agent_holds_the_recipe_word_for_word():
    assert recipe_text() in open(EXAMPLE, encoding='utf-8').read()


def test_the_recipe_as_written_learns_every_step_and_answers_whole_batches(run_harness):
    ns = '/recipe'
    recipe_module = {}
    exec(compile(recipe_text(), README, 'exec'), recipe_module)   # the doc's text, as is
    learned = {'transitions': 0, 'ends': 0, 'held': 0}
    answer_rows = []
    answering = [True]

    def learn(observation, action, reward, next_observation, terminated, truncated):
        learned['transitions'] += 1
        learned['ends'] += bool(terminated or truncated)

    recipe = recipe_module['Recipe'](lambda observation: 0, learn)
    run_harness.start_env(namespace=ns, parameters={'seed': 3, 'num_envs': NUM_ENVS})
    node = run_harness.monitor(ns)
    actions = node.create_publisher(Int64MultiArray, contract.TOPIC_ACTION, contract.STREAM_QOS)

    def answer(header, answers):
        if answers and answering[0]:
            answer_rows.append(len(answers))
            actions.publish(recipe_module['action_message'](header[0], header[1], 12345,
                                                            answers))

    def on_description(msg):
        recipe.on_description(json.loads(msg.data))

    # The worst order DDS may deliver in: every state taken in before the rewards that came
    # with it (the final rows wait for their rewards, rule 2).
    states, rewards = [], []

    def deliver(done) -> bool:
        while states or rewards:
            if states:
                header, rows = recipe_module['rows'](states.pop(0))
                answer(header, recipe.on_state(header, rows))
                learned['held'] += bool(recipe.held)
            else:
                for header, answers in recipe.on_reward(*recipe_module['rows'](rewards.pop(0))):
                    answer(header, answers)
        return done()

    node.create_subscription(String, contract.TOPIC_DESCRIPTION, on_description,
                             contract.LATCHED_QOS)
    node.create_subscription(Float64MultiArray, contract.TOPIC_REWARD, rewards.append,
                             contract.STREAM_QOS)
    node.create_subscription(Float64MultiArray, contract.TOPIC_STATE, states.append,
                             contract.STREAM_QOS)
    assert node.spin_until(lambda: deliver(lambda: learned['ends'] >= ENDS), 120), learned
    assert learned['held'] > 0                        # the order above did happen
    answering[0] = False        # the env's episodes stop where they are; what it sent is learned
    env = lambda key: node.counter(ENV_STATUS, key)   # noqa: E731
    assert node.spin_until(lambda: deliver(
        lambda: env('steps') > 0 and env('steps') == learned['transitions']
        and env('episodes') == learned['ends']), 30), (learned, node.status(ENV_STATUS))
    assert set(answer_rows) == {NUM_ENVS}
    assert env('steps') == NUM_ENVS * env('stepped_batches')
    assert env('rejected_malformed') == env('rejected_stale') == 0


def documented_keys() -> set[str]:
    text = open(README, encoding='utf-8').read()
    section = text[text.index('## Diagnostics'):text.index('## Start-up, loss')]
    keys = set()
    for line in section.splitlines():
        if line.startswith('| `'):
            keys.update(re.findall(r'`([a-z_<>]+)`', line.split('|')[1]))
    keys.update(re.findall(r'`([a-z_]+)` \(', section))     # the stopping rule's, in prose
    return keys


def test_every_diagnostics_and_description_key_the_nodes_publish_is_defined(run_harness):
    ns = '/keys'
    run_harness.start_env(namespace=ns, parameters={'num_envs': 4})
    run_harness.start_agent(namespace=ns)
    monitor = run_harness.monitor(ns)
    assert monitor.spin_until(lambda: monitor.counter(AGENT_STATUS, 'transitions') > 0
                              and monitor.counter(ENV_STATUS, 'steps') > 0, 60)
    defined = documented_keys()
    for status in (ENV_STATUS, AGENT_STATUS):
        keys = monitor.status(status)
        undefined = {k for k in keys if k not in defined
                     and not (k.startswith('rejected_') and 'rejected_<reason>' in defined)}
        assert not undefined, (status, undefined)
    assert monitor.counter(ENV_STATUS, 'run_id') == monitor.counter(AGENT_STATUS, 'run_id') \
        == monitor.description['run_id']
    text = open(README, encoding='utf-8').read()
    table = text[text.index('## The description'):text.index('## The model')]
    described = {k for line in table.splitlines() if line.startswith('| `')
                 for k in re.findall(r'`([a-z_]+)`', line.split('|')[1])}
    assert set(monitor.description) <= described, set(monitor.description) - described
