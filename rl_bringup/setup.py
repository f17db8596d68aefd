from glob import glob

from setuptools import find_packages, setup

package_name = 'rl_bringup'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='rl_ros2 maintainers',
    maintainer_email='maintainers@rl-ros2.invalid',
    description='Run orchestration for the RL nodes: parameter files, the demo, a ros2-run-style runner and topic inspection.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'compare_q_agents = rl_bringup.compare_q_agents:main',
            'demo = rl_bringup.demo:main',
            'bandit_demo = rl_bringup.bandit_demo:main',
            'bandit_experiments = rl_bringup.bandit_experiments:main',
            'plan = rl_bringup.plan:main',
            'run = rl_bringup.run:main',
            'topic = rl_bringup.topic:main',
        ],
    },
)
