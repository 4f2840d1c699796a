import os
from pathlib import Path

from setuptools import Extension, find_packages, setup

package_name = 'wire_graph'

# rcl's headers and libraries from the ROS prefix this workspace builds against (the venv's
# wheels, or /opt/ros/jazzy): include/<package>/ for each package rcl/subscription.h includes.
HEADER_PACKAGES = ['rcl', 'rmw', 'rcutils', 'rosidl_runtime_c', 'rosidl_typesupport_interface',
                   'rosidl_dynamic_typesupport', 'type_description_interfaces', 'service_msgs',
                   'builtin_interfaces', 'rcl_yaml_param_parser']
prefixes = [Path(path) for path in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if path]
prefix = next((path for path in prefixes if (path / 'include' / 'rcl' / 'rcl' / 'subscription.h').is_file()), None)
if prefix is None:
    raise SystemExit('wire_graph: no ROS prefix on AMENT_PREFIX_PATH has rcl\'s headers '
                     '(include/rcl/rcl/subscription.h): build in a ROS 2 Jazzy environment (make setup)')

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    ext_modules=[Extension(f'{package_name}.rcl_take', [str(Path(__file__).resolve().parent / 'src' / 'rcl_take.c')],
                           include_dirs=[str(prefix / 'include' / name) for name in HEADER_PACKAGES],
                           library_dirs=[str(prefix / 'lib')], runtime_library_dirs=[str(prefix / 'lib')],
                           libraries=['rcl', 'rmw', 'rcutils'],
                           extra_compile_args=['-std=c11', '-Wall', '-Wextra', '-Werror'])],
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='maintainers',
    maintainer_email='maintainers@wire-actuator-testbed.invalid',
    description='rclpy glue shared by the wire actuator nodes.',
    license='Apache-2.0',
)
