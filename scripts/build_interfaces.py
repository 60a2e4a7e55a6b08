"""Generate and compile the ROS interface packages PyPI lacks into a prefix (the venv).

    python scripts/build_interfaces.py [--prefix .venv] [--force]

The packages under ``interfaces/`` carry field-for-field copies of the real definitions, so
their RIHS01 type hashes are the real ones (tests/test_tf_interfaces.py checks TFMessage and
NavigateToPose against Jazzy's) and they talk to real robots, Nav2 and RViz: ``tf2_msgs``
(msg/TFMessage), ``nav2_msgs`` (action/NavigateToPose, Nav2 1.3.x), ``go2_interfaces``
(msg/WebRtcReq of go2_ros2_sdk) and ``unitree_api`` (msg/Request of unitree_ros2), the last
two for ``ea_nav_go2_relay``. ``interfaces/COLCON_IGNORE`` keeps a robot's colcon build from
building them over the system's. They are built with cmake, ament_cmake and rosidl from the
PyPI ``ros-jazzy-*`` wheels (``requirements-build.txt``) and the system compilers, into the
prefix (the venv: the wheels' ament prefix is the venv root, and their bootstrap puts
``<venv>/lib`` on the library path, so nothing else is needed at run time).

Skipped, per package, when
- a ROS install outside the prefix provides it (``AMENT_PREFIX_PATH``, e.g. /opt/ros/jazzy):
  the system's package is used, never shadowed;
- the prefix already holds this build of it (a stamp with the sources' hash).

One fix the wheels need: their exported ``*__rosidl_generator_py`` CMake targets name the wheel
build machine's Python and numpy include directories (/opt/python/cp311-cp311/...); they are
rewritten to this interpreter's (idempotent).
"""

from __future__ import annotations

import argparse
import hashlib
import os
import subprocess
import sys
import sysconfig
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SOURCES = ROOT / 'interfaces'
PACKAGES = ('tf2_msgs', 'nav2_msgs', 'go2_interfaces', 'unitree_api')  # build order
STAMP = '.ea_nav_interface.sha256'
WHEEL_PYTHON = '/opt/python/cp311-cp311'


def source_hash(package: str) -> str:
    """The package's sources and the pins it is built with (a new rosidl rebuilds it)."""
    digest = hashlib.sha256()
    for pins in ('requirements.txt', 'requirements-build.txt'):
        if (ROOT / pins).exists():
            digest.update((ROOT / pins).read_bytes())
    for path in sorted((SOURCES / package).rglob('*')):
        if path.is_file():
            digest.update(str(path.relative_to(SOURCES)).encode())
            digest.update(path.read_bytes())
    return digest.hexdigest()


def system_provider(package: str, prefix: Path) -> Path | None:
    """A prefix on AMENT_PREFIX_PATH, other than ours, that has the package (apt ROS)."""
    for entry in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        if not entry:
            continue
        path = Path(entry).resolve()
        if path == prefix:
            continue
        if (path / 'share' / 'ament_index' / 'resource_index' / 'packages' / package).exists():
            return path
    return None


def fix_wheel_cmake_exports(prefix: Path) -> int:
    """Point the wheels' rosidl_generator_py CMake exports at this Python; returns files fixed."""
    import numpy

    include = sysconfig.get_paths()['include']
    if not Path(include, 'Python.h').exists():
        sys.exit(f'[interfaces] {include}/Python.h is missing: install the Python headers')
    replacements = {
        f'{WHEEL_PYTHON}/include/python3.11': include,
        f'{WHEEL_PYTHON}/lib/python3.11/site-packages/numpy/_core/include': numpy.get_include(),
    }
    fixed = 0
    for path in prefix.glob('share/*/cmake/*__rosidl_generator_pyExport.cmake'):
        text = path.read_text()
        new = text
        for old, value in replacements.items():
            new = new.replace(old, value)
        if new != text:
            path.write_text(new)
            fixed += 1
    return fixed


def build(package: str, prefix: Path, jobs: int) -> None:
    build_dir = prefix / 'build-interfaces' / package
    env = dict(os.environ)
    env['AMENT_PREFIX_PATH'] = os.pathsep.join(
        [str(prefix), *[p for p in env.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]]
    )
    env['CMAKE_PREFIX_PATH'] = str(prefix)
    env['PATH'] = f'{prefix / "bin"}{os.pathsep}{env.get("PATH", "")}'
    python = prefix / 'bin' / 'python'
    steps = [
        [
            'cmake',
            '-S',
            str(SOURCES / package),
            '-B',
            str(build_dir),
            f'-DCMAKE_INSTALL_PREFIX={prefix}',
            f'-DPython3_EXECUTABLE={python if python.exists() else sys.executable}',
            '-DBUILD_TESTING=OFF',
            '-DCMAKE_BUILD_TYPE=Release',
        ],
        ['cmake', '--build', str(build_dir), '-j', str(jobs)],
        ['cmake', '--install', str(build_dir)],
    ]
    log_path = prefix / f'build-interfaces-{package}.log'
    with log_path.open('w') as log:
        for step in steps:
            result = subprocess.run(step, env=env, stdout=log, stderr=subprocess.STDOUT)
            if result.returncode != 0:
                log.flush()
                tail = log_path.read_text().splitlines()[-40:]
                sys.exit(
                    f'[interfaces] {package}: {" ".join(step[:2])} failed '
                    f'(log {log_path}):\n' + '\n'.join(tail)
                )


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--prefix', default=str(ROOT / '.venv'))
    parser.add_argument('--force', action='store_true', help='rebuild even when up to date')
    parser.add_argument('--jobs', type=int, default=2)
    args = parser.parse_args(argv)
    prefix = Path(args.prefix).resolve()
    fixed_exports = False
    for package in PACKAGES:
        provider = system_provider(package, prefix)
        if provider is not None:
            print(f'[interfaces] {package}: provided by {provider}, not built')
            continue
        stamp = prefix / 'share' / package / STAMP
        want = source_hash(package)
        if not args.force and stamp.exists() and stamp.read_text().strip() == want:
            continue
        if not fixed_exports:
            fix_wheel_cmake_exports(prefix)
            fixed_exports = True
        start = time.monotonic()
        print(f'[interfaces] building {package} into {prefix}')
        build(package, prefix, args.jobs)
        stamp.write_text(want + '\n')
        print(f'[interfaces] {package} built in {time.monotonic() - start:.0f} s')
    return 0


if __name__ == '__main__':
    sys.exit(main())
