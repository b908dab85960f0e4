"""Figures: scenes and rollouts, the loss curve (``render``), navigation episodes of any method: the rollout, the
navigator's trace, the GIF (``render_nav``, from ``episode_view``'s timeline of an episode), and the force field
of Fig. 4 (``field``)."""
