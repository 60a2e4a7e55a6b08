"""The layer rules of docs/DESIGN.md ("Layers"), checked on the source and at import time.

Layers, bottom to top: ``msg_adapters`` < ``ea_nav_core`` < ``ea_nav_ros``. Nothing imports a
layer above its own, and the two lower layers import no ROS client library: ``msg_adapters``
imports no rclpy, ``ea_nav_core`` no rclpy and no launch.

The static check reads every file with ``ast``: every ``import`` and ``from ... import``,
including those inside functions and classes, relative imports resolved against the file's
package, and ``importlib.import_module`` / ``__import__`` calls with a literal name. The
import-time check imports every module and looks at ``sys.modules`` (what third-party code
pulls in transitively).
"""

from __future__ import annotations

import ast
import pkgutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LAYERS = ('msg_adapters', 'ea_nav_core', 'ea_nav_ros')  # bottom to top
ROS_CLIENTS = {
    'msg_adapters': {'rclpy'},
    'ea_nav_core': {'rclpy', 'launch', 'launch_ros'},
}


def forbidden_for(package: str) -> set[str]:
    """Top-level names ``package`` may not import: the layers above it and its ROS bans."""
    above = set(LAYERS[LAYERS.index(package) + 1 :])
    return above | ROS_CLIENTS.get(package, set())


def _resolve(module: str, is_package: bool, level: int, name: str | None) -> str:
    """The absolute name of ``from <level dots><name> import ...`` written in ``module``."""
    if level == 0:
        return name or ''
    parts = module.split('.') if is_package else module.split('.')[:-1]
    if level - 1 >= len(parts):
        raise ImportError(f'{module}: relative import beyond the top-level package')
    base = parts[: len(parts) - (level - 1)]
    return '.'.join([*base, name] if name else base)


def imported_names(source: str, module: str, is_package: bool = False) -> list[tuple[int, str]]:
    """(line, absolute module name) of every import in ``source``, the file of ``module``."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = _resolve(module, is_package, node.level, node.module)
            found.append((node.lineno, base))
            # `from pkg import name`: name may be a submodule (`from . import poses`)
            found += [(node.lineno, f'{base}.{a.name}'.strip('.')) for a in node.names]
        elif isinstance(node, ast.Call) and _is_dynamic_import(node.func):
            if node.args and isinstance(node.args[0], ast.Constant):
                if isinstance(node.args[0].value, str):
                    found.append((node.lineno, node.args[0].value))
    return found


def _is_dynamic_import(func: ast.expr) -> bool:
    if isinstance(func, ast.Name):
        return func.id in ('__import__', 'import_module')
    return isinstance(func, ast.Attribute) and func.attr == 'import_module'


def violations(source: str, module: str, is_package: bool = False) -> list[str]:
    """The imports in ``source`` (of ``module``) that break its layer's rules."""
    package = module.split('.')[0]
    banned = forbidden_for(package)
    return [
        f'{module}:{line} imports {name} ({package} may not import {name.split(".")[0]})'
        for line, name in imported_names(source, module, is_package)
        if name.split('.')[0] in banned
    ]


def _source_files(package: str) -> list[tuple[Path, str, bool]]:
    """(path, module name, is a package __init__) of every .py file of ``package``."""
    files = []
    for path in sorted((ROOT / package).rglob('*.py')):
        parts = list(path.relative_to(ROOT).with_suffix('').parts)
        is_package = parts[-1] == '__init__'
        if is_package:
            parts = parts[:-1]
        files.append((path, '.'.join(parts), is_package))
    return files


@pytest.mark.parametrize('package', ['msg_adapters', 'ea_nav_core'])
def test_layers_import_nothing_above_them_and_no_ros_client(package):
    files = _source_files(package)
    assert len(files) > 5, f'{package}: too few files found under {ROOT / package}'
    imports, bad = 0, []
    for path, module, is_package in files:
        source = path.read_text()
        imports += len(imported_names(source, module, is_package))
        bad += violations(source, module, is_package)
    assert imports > 10 * len(files) // 2, 'the scan found almost no imports: is it reading?'
    assert not bad, '\n'.join(bad)


def test_ea_nav_ros_is_the_top_layer():
    assert forbidden_for('ea_nav_ros') == set()
    assert forbidden_for('ea_nav_core') == {'ea_nav_ros', 'rclpy', 'launch', 'launch_ros'}
    assert forbidden_for('msg_adapters') == {'ea_nav_core', 'ea_nav_ros', 'rclpy'}


@pytest.mark.parametrize(
    ('module', 'source', 'forbidden'),
    [
        ('msg_adapters.fake', 'def decode(msg):\n    import rclpy\n    return msg\n', 'rclpy'),
        (
            'ea_nav_core.fake',
            'class A:\n    def m(self):\n        from rclpy.node import Node\n',
            'rclpy.node',
        ),
        ('msg_adapters.fake', 'from ea_nav_core.frames import wrap_angle\n', 'ea_nav_core.frames'),
        (
            'ea_nav_core.sim.fake',
            'def f():\n    from ea_nav_ros.node import EANavNode\n',
            'ea_nav_ros.node',
        ),
        ('ea_nav_core.fake', 'import importlib\nimportlib.import_module("launch")\n', 'launch'),
        ('msg_adapters.fake', 'x = __import__("ea_nav_ros.node")\n', 'ea_nav_ros.node'),
        ('ea_nav_core', 'if True:\n    import launch_ros.actions as a\n', 'launch_ros.actions'),
    ],
)
def test_the_static_check_finds_forbidden_imports_anywhere(module, source, forbidden):
    is_package = module == 'ea_nav_core'
    found = violations(source, module, is_package)
    assert len(found) >= 1 and f'imports {forbidden} ' in found[0], found


@pytest.mark.parametrize(
    ('module', 'source', 'resolved'),
    [
        ('msg_adapters.builders', 'from . import poses\n', 'msg_adapters.poses'),
        ('msg_adapters.builders', 'from .poses import yaw_to_quaternion\n', 'msg_adapters.poses'),
        ('ea_nav_core.sim.expert', 'from ..frames import wrap_angle\n', 'ea_nav_core.frames'),
        ('ea_nav_core.frames', 'from msg_adapters.poses import yaw_to_quaternion\n', None),
        ('ea_nav_core.fake', 'import rclpyish\n', None),  # a name that only starts alike
    ],
)
def test_the_static_check_allows_what_the_layers_allow(module, source, resolved):
    names = [name for _, name in imported_names(source, module)]
    if resolved is not None:
        assert resolved in names, names
    assert violations(source, module) == []


def test_a_relative_import_cannot_leave_its_top_level_package():
    with pytest.raises(ImportError, match='beyond the top-level package'):
        imported_names('from ...ea_nav_ros import node\n', 'ea_nav_core.sim.fake')


def _modules(package: str) -> list[str]:
    names = [package]
    for info in pkgutil.walk_packages([str(ROOT / package)], prefix=f'{package}.'):
        names.append(info.name)
    return names


@pytest.mark.parametrize('package', ['msg_adapters', 'ea_nav_core'])
def test_layer_imports_without_rclpy(package):
    modules = _modules(package)
    assert len(modules) > 1, f'{package} has no modules'
    code = (
        'import importlib, sys\n'
        f'for name in {modules!r}:\n'
        '    importlib.import_module(name)\n'
        "bad = sorted(m for m in sys.modules if m == 'rclpy' or m.startswith('rclpy.'))\n"
        "print(','.join(bad))\n"
    )
    out = subprocess.run(
        [sys.executable, '-c', code], capture_output=True, text=True, cwd=ROOT, timeout=300
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == '', f'{package} pulled in rclpy: {out.stdout.strip()}'


# Inside ea_nav_core: the datasets sit below both training and evaluation. Evaluation reads
# only the training log format from train/ (the training curves of its report).
CORE_RULES = {
    'ea_nav_core.data': ('ea_nav_core.train', 'ea_nav_core.evaluate'),
    'ea_nav_core.evaluate': ('ea_nav_core.train',),
}
CORE_ALLOWED = {'ea_nav_core.train.metrics_log'}


def core_violations(source: str, module: str, is_package: bool = False) -> list[str]:
    bad = []
    for owner, banned in CORE_RULES.items():
        if module != owner and not module.startswith(owner + '.'):
            continue
        for line, name in imported_names(source, module, is_package):
            hit = [b for b in banned if name == b or name.startswith(b + '.')]
            allowed = any(name == a or name.startswith(a + '.') for a in CORE_ALLOWED)
            if hit and not allowed:
                bad.append(f'{module}:{line} imports {name} ({owner} may not import {hit[0]})')
    return bad


def test_datasets_sit_below_training_and_evaluation():
    files = [f for f in _source_files('ea_nav_core') if f[1].startswith(tuple(CORE_RULES))]
    assert sum(f[1].startswith('ea_nav_core.data') for f in files) >= 5
    bad = []
    for path, module, is_package in files:
        bad += core_violations(path.read_text(), module, is_package)
    assert not bad, '\n'.join(bad)
    # and the check sees such an import where there is one
    assert core_violations('def f():\n    from ..train.loop import train\n', 'ea_nav_core.data.x')
    assert not core_violations(
        'from ea_nav_core.train.metrics_log import read_metrics_csv\n', 'ea_nav_core.evaluate.x'
    )
