from setuptools import find_packages, setup

package_name = 'rl_runtime'

setup(
    name=package_name,
    version='0.2.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', ['config/fastdds_loopback.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='rl_ros2 maintainers',
    maintainer_email='maintainers@rl-ros2.invalid',
    description='The shared node runtime: parameters from configs, the node main loop with its hot path, launching node processes, and the run monitor.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
        ],
    },
)
