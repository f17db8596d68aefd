from setuptools import find_packages, setup

package_name = 'rl_msgs_py'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml', 'README.md']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='rl_ros2 maintainers',
    maintainer_email='maintainers@rl-ros2.invalid',
    description='The message contract shared by the RL env and agent nodes: topic names, QoS profiles and conversions onto standard common_interfaces types.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            
        ],
    },
)
