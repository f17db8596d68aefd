from setuptools import find_packages, setup

package_name = 'rl_gym'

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
    description='The Gymnasium API over ROS: RosEnv and RosVectorEnv (rl_ros2/RosEnv-v0) drive '
                'a running env node; an adapter to Stable-Baselines3 VecEnv.',
    license='Apache-2.0',
)
