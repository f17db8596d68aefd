"""The contract's agent recipe (rl_msgs_py/README.md, "Writing your own agent"), run as written
without ROS: a state message that arrives before the rewards of its steps is held whole, and
once they are in it is learned and answered exactly as if it had come after them."""
import os
import re

README = os.path.join(os.path.dirname(__file__), '..', 'README.md')
RUN = 7


def recipe():
    text = open(README, encoding='utf-8').read()
    code = re.search(r'<!-- recipe -->\n```python\n(.*?)```\n<!-- /recipe -->', text,
                     re.S).group(1)
    module = {}
    exec(compile(code, README, 'exec'), module)
    learned, chosen = [], []

    def choose(observation):
        chosen.append(observation)
        return 2

    def learn(*transition):
        learned.append(transition)
    r = module['Recipe'](choose, learn)
    r.on_description({'run_id': RUN})
    return r, learned, chosen


def play(held_first: bool):
    r, learned, chosen = recipe()
    header = [RUN, 0]
    assert r.on_state(header, [[0, 0, 0, 5.0], [1, 0, 0, 6.0]]) == [(0, 0, 0, 2), (1, 0, 0, 2)]
    step = [[0, 0, 1, 9.0], [1, 0, 1, 10.0]]
    rewards = [[0, 0, 1, 0.5, 0, 0], [1, 0, 1, 1.0, 1, 0]]
    if held_first:
        assert r.on_state(header, step) == []                       # held: no rewards yet
        answered = r.on_reward(header, rewards)
    else:
        assert r.on_reward(header, rewards) == []
        answered = [(header, r.on_state(header, step))]
    return answered, learned, chosen


def test_a_state_held_for_its_rewards_is_learned_and_answered_as_one_that_came_after_them():
    held = play(held_first=True)
    assert held == play(held_first=False)
    answered, learned, chosen = held
    assert answered == [([RUN, 0], [(0, 0, 1, 2)])]      # env 1's episode ended: no answer
    assert learned == [([5.0], 2, 0.5, [9.0], False, False), ([6.0], 2, 1.0, [10.0], True, False)]
    assert chosen == [[5.0], [6.0], [9.0]]
