from setuptools import find_packages, setup

package_name = 'rl_agent_node'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='rl_ros2 maintainers',
    maintainer_email='maintainers@rl-ros2.invalid',
    description='A ROS 2 node running tabular RL agents (Q-learning, bandit strategies) over the rl_msgs_py contract.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'agent_node = rl_agent_node.agent_node:main',
            'a3c_learner = rl_agent_node.a3c_learner:main',
        ],
    },
)
