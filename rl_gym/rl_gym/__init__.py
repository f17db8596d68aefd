"""The Gymnasium API over ROS: ``import rl_gym`` registers ``rl_ros2/RosEnv-v0``.

    gym.make('rl_ros2/RosEnv-v0', namespace='/lab1')                       # rl_gym.envs.RosEnv
    gym.make_vec('rl_ros2/RosEnv-v0', num_envs=16, namespace='/lab1')      # RosVectorEnv

(``gym.make('rl_gym:rl_ros2/RosEnv-v0', ...)`` imports this package itself.) Importing it
loads no ROS: the classes are imported when an env is made.
"""
import gymnasium as gym

ENV_ID = 'rl_ros2/RosEnv-v0'

if ENV_ID not in gym.registry:
    # nondeterministic: reset(seed=...) cannot reseed the env node (its seed parameter does),
    # so the checker's seeded-determinism comparisons do not apply.
    gym.register(id=ENV_ID, entry_point='rl_gym.envs:RosEnv',
                 vector_entry_point='rl_gym.envs:RosVectorEnv', nondeterministic=True)
