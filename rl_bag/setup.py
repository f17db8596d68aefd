from glob import glob

from setuptools import find_packages, setup

package_name = 'rl_bag'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.xml')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='rl_ros2 maintainers',
    maintainer_email='maintainers@rl-ros2.invalid',
    description='Records RL runs to rosbag2-compatible MCAP, replays them, and analyses them from the file alone.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'bag = rl_bag.bag_cli:main',
        ],
    },
)
