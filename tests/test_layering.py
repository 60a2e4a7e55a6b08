"""DESIGN.md's layering: ea_nav_core and msg_adapters never import rclpy."""

import pkgutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _modules(package: str) -> list[str]:
    pkg_dir = ROOT / package
    names = [package]
    for info in pkgutil.walk_packages([str(pkg_dir)], prefix=f'{package}.'):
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
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         cwd=ROOT, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == '', f'{package} pulled in rclpy: {out.stdout.strip()}'
