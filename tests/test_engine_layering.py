"""Imports flow one way (docs/architecture.md): the engine loads no analysis or face module,
and the thermal package, whose step physics the kernel calls, never loads the engine."""

from __future__ import annotations

import json
import subprocess
import sys

# analyses and faces: to the right of the engine
_RIGHT_OF_ENGINE = ("fastsim_panel.label", "fastsim_panel.performance", "fastsim_panel.calibrate",
                    "fastsim_panel.diagnose", "fastsim_panel.batch", "fastsim_panel.epa",
                    "fastsim_panel.cli", "fastsim_panel.dashboard", "fastsim_panel.thermal.tuning")


def _modules_loaded_by(module: str) -> list[str]:
    """The fastsim_panel modules a fresh interpreter has loaded after ``import module``."""
    code = (f"import sys, json; import {module}; "
            "print(json.dumps(sorted(m for m in sys.modules if m.startswith('fastsim_panel'))))")
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def _under(mods: list[str], prefixes) -> list[str]:
    return [m for m in mods if any(m == p or m.startswith(p + ".") for p in prefixes)]


def test_engine_loads_no_analysis_or_face():
    mods = _modules_loaded_by("fastsim_panel.engine")
    assert "fastsim_panel.engine.kernel" in mods  # the probe sees what it should
    assert _under(mods, _RIGHT_OF_ENGINE) == []


def test_thermal_step_physics_does_not_load_the_engine():
    for module in ("fastsim_panel.thermal.step", "fastsim_panel.thermal", "fastsim_panel.thermal.tuning"):
        mods = _modules_loaded_by(module)
        assert module in mods
        assert _under(mods, ("fastsim_panel.engine",)) == [], module
