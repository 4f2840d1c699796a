from setuptools import find_packages, setup

package_name = 'wire_recorder_node'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='maintainers',
    maintainer_email='maintainers@wire-actuator-testbed.invalid',
    description='ROS 2 node recording the graph to rosbag2 bags (MCAP), and the bag format it writes and the tools read.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'wire_recorder = wire_recorder_node.node:main',
        ],
    },
)
