from setuptools import find_packages, setup

package_name = 'wire_bringup'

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
    description='Starts and supervises the three testbed nodes (wire-sim CLI).',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'wire-sim = wire_bringup.entry:main',
            'wire_container = wire_bringup.container:main',
        ],
    },
)
