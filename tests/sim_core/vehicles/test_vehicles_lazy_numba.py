"""numba stays out of imports: ``hil-bridge --help`` and ``import sim_core.vehicles`` must stay quick."""

from __future__ import annotations

import subprocess
import sys


def test_importing_the_vehicle_api_does_not_import_numba() -> None:
    code = (
        "import sys, sim_core.vehicles, hil_bridge.cli, hil_bridge.commands.validate, hil_bridge.benchmarks.model;"
        "print('numba' in sys.modules)"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert res.stdout.strip() == "False"


def test_building_a_vehicle_loads_the_kernels() -> None:
    code = (
        "import sys; from sim_core.vehicles import build_vehicle; v = build_vehicle('slocum-hybrid');"
        "v.advance(1); print('numba' in sys.modules, v.t_ns)"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert res.stdout.split() == ["True", "200000000"]
