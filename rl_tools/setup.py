from setuptools import find_packages, setup

package_name = 'rl_tools'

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
    description='Stand-ins for the ros2cli verbs this project needs on machines without ros2cli: run, topic (list, info, type, find, echo, hz, bw, pub), node (list, info), param (list, get, set, dump, describe, load), service (list, type, find, call), lifecycle (nodes, get, set, list) and the graph daemon.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'run = rl_tools.run:main',
            'topic = rl_tools.front:topic',
            'node = rl_tools.front:node',
            'param = rl_tools.front:param',
            'service = rl_tools.front:service',
            'daemon = rl_tools.daemon:main',
            'lifecycle = rl_tools.front:lifecycle',
        ],
    },
)
