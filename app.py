"""fastsim_panel dashboard: ``panel serve app.py`` opens it on the bundled workbook.

Set ``FASTSIM_PANEL_WORKBOOK=/path/to/vehicles.xlsx`` to start on another workbook
(or use ``fastsim-panel serve --workbook``).
"""

import os

from fastsim_panel.dashboard.app import build_app

if __name__.startswith("bokeh"):  # `panel serve app.py` runs the module as bokeh_app_*
    build_app(os.environ.get("FASTSIM_PANEL_WORKBOOK") or None).servable(title="fastsim_panel")
