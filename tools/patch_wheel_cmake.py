#!/usr/bin/env python3
"""Point the ROS 2 wheels' exported CMake files at this interpreter.

The ros-jazzy-* wheels are built in a manylinux container whose Python lives in
/opt/python/cp311-cp311.  About twenty ``share/**/*Export.cmake`` files (the
rosidl_generator_py targets of std_msgs, builtin_interfaces, ...) hard-code that
interpreter's include dir and numpy's include dir in INTERFACE_INCLUDE_DIRECTORIES,
and CMake refuses to configure any interface package that links them:

    Imported target "std_msgs::std_msgs__rosidl_generator_py" includes
    non-existent path "/opt/python/cp311-cp311/include/python3.11"

This script rewrites those two paths to ``sysconfig`` 's include dir and
``numpy.get_include()`` of the interpreter running it.  Run it with the venv's
python.  It is idempotent: a patched file no longer matches and is left alone.

Usage: python tools/patch_wheel_cmake.py [--prefix PREFIX] [--check] [-q]
"""

import argparse
import os
import re
import sys
import sysconfig
from pathlib import Path

# /opt/python/cp311-cp311/include/python3.11
PY_INCLUDE_RE = re.compile(r'/opt/python/cp3\d+-cp3\d+t?/include/python3\.\d+t?')
# /opt/python/cp311-cp311/lib/python3.11/site-packages/numpy/_core/include (numpy 2)
# or .../numpy/core/include (numpy 1)
NUMPY_INCLUDE_RE = re.compile(
    r'/opt/python/cp3\d+-cp3\d+t?/lib/python3\.\d+t?/site-packages/numpy/(?:_core|core)/include')


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--prefix', default=sys.prefix,
                    help='install prefix holding share/ (default: this venv, %(default)s)')
    ap.add_argument('--check', action='store_true',
                    help='only report; exit 1 if any file still needs patching')
    ap.add_argument('-q', '--quiet', action='store_true')
    args = ap.parse_args(argv)

    py_include = sysconfig.get_paths()['include']
    if not Path(py_include, 'Python.h').is_file():
        print(f'patch_wheel_cmake: {py_include}/Python.h not found: this interpreter has no '
              'development headers', file=sys.stderr)
        return 2
    try:
        import numpy
    except ImportError:
        print('patch_wheel_cmake: numpy is not importable from ' + sys.executable,
              file=sys.stderr)
        return 2
    np_include = numpy.get_include()

    share = Path(args.prefix, 'share')
    if not share.is_dir():
        print(f'patch_wheel_cmake: {share} does not exist', file=sys.stderr)
        return 2

    pending = []
    for path in sorted(share.rglob('*Export.cmake')):
        text = path.read_text(encoding='utf-8')
        new = PY_INCLUDE_RE.sub(py_include, text)
        new = NUMPY_INCLUDE_RE.sub(np_include, new)
        if new != text:
            pending.append((path, new))

    if args.check:
        for path, _ in pending:
            print(f'needs patch: {path}')
        return 1 if pending else 0

    for path, new in pending:
        tmp = path.with_name(path.name + '.tmp')
        tmp.write_text(new, encoding='utf-8')
        os.replace(tmp, path)
    if not args.quiet:
        print(f'patch_wheel_cmake: patched {len(pending)} file(s) under {share} '
              f'(python include {py_include}, numpy include {np_include})')
    return 0


if __name__ == '__main__':
    sys.exit(main())
