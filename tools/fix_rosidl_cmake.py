"""Repair the include directories hard-coded in the ROS Jazzy wheels' CMake exports.

The `ros-*` wheels ship `share/*/cmake/export_*__rosidl_generator_pyExport.cmake`
files whose INTERFACE_INCLUDE_DIRECTORIES name the wheel build machine's Python
and numpy headers (`/opt/python/cp3XX-cp3XX/...`). CMake refuses to generate a
build for any interface package that links them. This rewrites those entries to
the running interpreter's include directory and `numpy.get_include()`.

Run it with the virtual environment's Python; it is idempotent and prints how
many files it changed. Exit status 1 if a file could not be repaired.
"""

import glob
import os
import re
import sys
import sysconfig

import numpy

PROPERTY = re.compile(r'(INTERFACE_INCLUDE_DIRECTORIES\s+")([^"]*)(")')
PYTHON_INCLUDE = re.compile(r'/include/python3\.\d+$')
NUMPY_INCLUDE = re.compile(r'/numpy/(_core|core)/include$')


def repaired(value, python_include, numpy_include):
    """Return the include-directory list `value` with the wheel-machine paths replaced."""
    out = []
    for entry in value.split(';'):
        if PYTHON_INCLUDE.search(entry):
            entry = python_include
        elif NUMPY_INCLUDE.search(entry):
            entry = numpy_include
        if entry and entry not in out:
            out.append(entry)
    return ';'.join(out)


def main(prefix=sys.prefix):
    python_include = sysconfig.get_paths()['include']
    numpy_include = numpy.get_include()
    for path in (python_include, numpy_include):
        if not os.path.isdir(path):
            print(f'fix_rosidl_cmake: include directory {path} does not exist', file=sys.stderr)
            return 1
    pattern = os.path.join(prefix, 'share', '*', 'cmake',
                           'export_*__rosidl_generator_pyExport.cmake')
    files = sorted(glob.glob(pattern))
    changed = 0
    for name in files:
        with open(name, encoding='utf-8') as f:
            text = f.read()
        new = PROPERTY.sub(
            lambda m: m.group(1) + repaired(m.group(2), python_include, numpy_include)
            + m.group(3), text)
        if new != text:
            with open(name, 'w', encoding='utf-8') as f:
                f.write(new)
            changed += 1
    bad = [n for n in files if '/opt/python/' in open(n, encoding='utf-8').read()]
    print(f'fix_rosidl_cmake: {len(files)} export files, {changed} repaired, {len(bad)} still bad')
    return 1 if bad else 0


if __name__ == '__main__':
    sys.exit(main())
