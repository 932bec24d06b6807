"""The Panel dashboard (browser app) of fastsim_panel.

Layers: :mod:`.state` (param classes, no Panel), :mod:`.plots` (Bokeh figures),
:mod:`.pages` and :mod:`.app` (Panel views).  Only ``app.py`` at the repository
root and the ``serve`` command import the Panel parts; ``import fastsim_panel``
never does.  Build the app with :func:`fastsim_panel.dashboard.app.build_app`.
"""
