from setuptools import find_packages, setup

package_name = 'rl_experiments'

setup(
    name=package_name,
    version='0.2.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='rl_ros2 maintainers',
    maintainer_email='maintainers@rl-ros2.invalid',
    description='Research command lines over the env and agent: Q-table vs Q-network comparison, the bandit testbed, planning.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'compare_q_agents = rl_experiments.compare_q_agents:main',
            'bandit_experiments = rl_experiments.bandit_experiments:main',
            'plan = rl_experiments.plan:main',
            'a3c_study = rl_experiments.a3c_study:main',
            'learning_study = rl_experiments.learning_study:main',
        ],
    },
)
