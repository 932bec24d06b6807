"""Generic OBD-II CSV logs with units in brackets, whose fuel comes from the mass air flow.

Layout (e.g. the KIT Automotive OBD-II Dataset): ``Time`` as clock time ``hh:mm:ss.fff``, then one
column per PID named ``Name [unit]`` (``Vehicle Speed Sensor [km/h]``, ``Air Flow Rate from Mass
Flow Sensor [g/s]``, ``Engine Coolant Temperature [°C]``; a degree sign mis-decoded as ``Â°`` is
mended), each row holding the last reading of every PID.  With no fuel channel, fuel is estimated
from the mass air flow (:mod:`fastsim_panel.recordings.maf`) and the recording says it is a MAF
proxy.  Known names: ``channels.toml`` ``[formats.obd.names]``.
"""

from __future__ import annotations

from fastsim_panel.recordings._pipeline import Parsed
from fastsim_panel.recordings._table import Table
from fastsim_panel.recordings.channels import FormatSpec
from fastsim_panel.recordings.loggers import parse_clock_log


def parse(table: Table, spec: FormatSpec, notes: list[str]) -> Parsed:
    """Rows of a generic OBD-II log."""
    return parse_clock_log(table, spec, notes, sparse=False)
