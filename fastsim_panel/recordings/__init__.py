"""Measured drive recordings: readers that normalise names and units at the boundary.

:func:`load_recording` reads these formats, detected from the header (:data:`FORMATS`):

``generic``
    CSV (``,`` ``;`` or tab) or ``.xlsx`` with ``time_s`` (or date-time stamps in
    ``timestamp`` / ``datetime``), a speed column
    (``speed_mps``, ``speed_mph`` or ``speed_kmh``) and a measured energy channel:
    ``fuel_power_kw``, ``fuel_rate_g_per_s``, ``fuel_flow_cc_per_s``,
    ``battery_power_kw`` (positive = discharging) or ``battery_voltage_v`` +
    ``battery_current_a`` (positive = discharging).  Optional: ``soc`` [0-1] or
    ``soc_pct``, ``engine_temp_c``, ``ambient_temp_c``, ``cabin_temp_c``,
    ``elevation_m``, ``grade`` [-], ``aux_power_kw``, ``hvac_power_kw`` and any other
    numeric column (kept under its normalised name).  Units may also be written in
    brackets (``Speed [km/h]``) or in a second header row.
``anl_d3``
    Argonne Downloadable Dynamometer Database test files (``Time[s]``,
    ``Dyno_Spd[mph]``, ``Eng_FuelFlow_Direct_DI[ccps]``, ...).
``tum_bmw_i3``
    TUM "Battery and Heating Data in Real Driving Cycles" BMW i3 trips (``;``,
    latin-1, 10 Hz, ``Battery Current [A]`` negative = discharge).
``carscanner``, ``leafspy``, ``torque``, ``obd``
    Phone and OBD-II logger files as the apps write them: Car Scanner's CSV export
    (:mod:`.carscanner`), LeafSpy logs of a Nissan Leaf (:mod:`.leafspy`), Torque Pro trip logs
    (:mod:`.torque`) and generic OBD-II logs with units in brackets whose fuel comes from the mass
    air flow (:mod:`.obd`, :mod:`.maf`).  Their channel names and units are data: the table
    ``channels.toml`` beside this module (:mod:`.channels`).  A file holding several drives is
    split at key-off (:func:`list_drives`, ``drive=`` of :func:`load_recording`).

Whatever the format, the result is a :class:`Recording` on a 1 s grid whose channels use the
names above; fuel volume or mass flow is turned into fuel power with the fuel's density and lower
heating value, and battery voltage x current into battery power.

Resampling: rates (speed, powers, flows, current) are averaged over each 1 s step
(:func:`fastsim_panel.cycle.interval_mean`, which keeps distance and energy);
states (temperatures, SOC, elevation, voltage) are interpolated.  Missing cells
are filled by linear interpolation in time and every fill, gap and resampling is
written to :attr:`Recording.notes`.  A file with an unknown layout gets one error naming its
columns and the names each format would have taken.
"""

from fastsim_panel.recordings._load import (
    FORMATS,
    detect_format,
    list_drives,
    load_drives,
    load_recording,
)
from fastsim_panel.recordings._model import (
    ENERGY_CHANNELS,
    GASOLINE_DENSITY_KG_PER_L,
    GASOLINE_LHV_KJ_PER_KG,
    RATE_CHANNELS,
    Recording,
)
from fastsim_panel.recordings.drives import DriveInfo
from fastsim_panel.recordings.tables import (
    VARIABLE_MAP_ANL_D3,
    VARIABLE_MAP_GENERIC,
    VARIABLE_MAP_TUM_BMW_I3,
    VARIABLE_MAPS,
)

__all__ = [
    "ENERGY_CHANNELS", "FORMATS", "GASOLINE_DENSITY_KG_PER_L", "GASOLINE_LHV_KJ_PER_KG", "RATE_CHANNELS",
    "DriveInfo", "Recording", "VARIABLE_MAPS", "VARIABLE_MAP_ANL_D3", "VARIABLE_MAP_GENERIC",
    "VARIABLE_MAP_TUM_BMW_I3", "detect_format", "list_drives", "load_drives", "load_recording",
]
