"""Test helper: recordings of a vehicle whose true parameters the test sets (engine output + noise)."""

from pathlib import Path

import numpy as np
import pandas as pd

from fastsim_panel.cycle import load_cycle
from fastsim_panel.engine import simulate


def fuel_recording(folder: Path, vehicle, cycle_name: str, seed: int, noise_kw: float = 0.5) -> Path:
    """CSV recording (time, speed, fuel power [kW]) of ``vehicle`` on a bundled cycle, with Gaussian
    noise of ``noise_kw`` [kW]; written to ``folder`` and its path returned."""
    cyc = load_cycle(cycle_name)
    fuel = simulate(vehicle, cyc).fuel_kw
    rng = np.random.default_rng(seed)
    path = Path(folder) / f"{cycle_name}_{seed}.csv"
    pd.DataFrame({"time_s": cyc.time_s, "speed_mps": cyc.speed_mps,
                  "fuel_power_kw": fuel + rng.normal(0, noise_kw, len(fuel))}).to_csv(path, index=False)
    return path
