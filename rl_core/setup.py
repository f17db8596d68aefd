from setuptools import find_packages, setup

package_name = 'rl_core'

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
    description='Pure building blocks shared by environments, algorithms and tools, with no ROS: validated configs, random streams, exact models, batches, checkpoints and the one rollout loop.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
        ],
    },
)
