"""The public API: everything re-exported resolves, and importing stays light."""

from __future__ import annotations

import subprocess
import sys

import utm_toolkit


def test_every_export_resolves() -> None:
    for name in utm_toolkit.__all__:
        assert getattr(utm_toolkit, name) is not None, name


def test_import_does_not_pull_heavy_dependencies() -> None:
    code = ("import sys, utm_toolkit; heavy = [m for m in ('numba', 'fcl', 'trimesh', 'casadi', "
            "'meshcat', 'ompl', 'pandas', 'matplotlib', 'scipy') if m in sys.modules]; "
            "print(','.join(heavy))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""
