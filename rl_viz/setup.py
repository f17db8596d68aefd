from setuptools import find_packages, setup

package_name = 'rl_viz'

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
    description='Live view of a run: a Foxglove WebSocket bridge, its layout and an RViz config.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'foxglove_bridge = rl_viz.foxglove_bridge:main',
            'foxglove_layout = rl_viz.view_files:foxglove_layout_main',
            'rviz_config = rl_viz.view_files:rviz_config_main',
        ],
    },
)
