"""``fdms serve``: the viser dashboard over the MuJoCo simulation.

``Dashboard(DashboardConfig(...)).start()`` -> bound port; ``.stop()`` joins every
thread. Modules: ``meshes`` (MjModel -> trimesh, pure), ``scene`` (one node per body,
changed poses only), ``ghost`` (unprojected input hand), ``server`` (loopback bind,
busy port, no share button), ``control`` (one controlling tab), ``core`` (shared state
and actions), ``session`` (one GUI per tab), ``panels/`` (one module per panel),
``app`` (wiring and the live loop).
"""
