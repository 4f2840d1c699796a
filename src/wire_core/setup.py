from setuptools import find_packages, setup

package_name = 'wire_core'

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
    description='Pure physics and control core of the wire actuator testbed (plant model, discretization, control laws); no ROS dependency.',
    license='Apache-2.0',
)
