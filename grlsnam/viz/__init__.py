"""Figures: scenes and rollouts (``render``), navigator traces (``render_nav``), and the force field
of Fig. 4 (``field``)."""
