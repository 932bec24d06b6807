"""Car Scanner (Android/iOS OBD-II app) CSV export.

Layout: a header ``time,"Channel (unit)",...`` with units in the names (``℃``, ``km/h``, ``kW``,
``V``, ``A``, ``%``), then one row per reading of ONE channel (the other cells empty), stamped with
the phone's clock time ``hh:mm:ss.fff``, which restarts at midnight; each channel updates at its
own rate.  Each channel is interpolated between its own readings; the clock is continued across
midnight (:func:`fastsim_panel.recordings.loggers.clock_seconds`).  Known names:
``channels.toml`` ``[formats.carscanner.names]``.
"""

from __future__ import annotations

from fastsim_panel.recordings._pipeline import Parsed
from fastsim_panel.recordings._table import Table
from fastsim_panel.recordings.channels import FormatSpec
from fastsim_panel.recordings.loggers import parse_clock_log


def parse(table: Table, spec: FormatSpec, notes: list[str]) -> Parsed:
    """Rows of a Car Scanner export (sparse: one channel per row)."""
    return parse_clock_log(table, spec, notes, sparse=True)
