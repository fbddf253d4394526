"""One module per dashboard panel. A panel is built per browser tab from its
``ClientSession``, maps widgets to ``TeleopCore`` actions and draws the core's state
(``refresh``), fast values (``refresh_live``) and its enabled state (``set_enabled``)."""
