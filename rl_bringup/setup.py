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
        ('share/' + package_name + '/launch', glob('launch/*.launch.py')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='rl_ros2 maintainers',
    maintainer_email='maintainers@rl-ros2.invalid',
    description='Bringup: the demos, their parameter files and launch files.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'demo = rl_bringup.demo:main',
            'bandit_demo = rl_bringup.bandit_demo:main',
            'a3c_demo = rl_bringup.a3c_demo:main',
            'deep_demo = rl_bringup.deep_demo:main',
        ],
    },
)
