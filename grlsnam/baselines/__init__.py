"""Classic and deep-RL baselines under identical sensing (paper §4, G.2, I.1).

Global references (whole true map): :mod:`.astar` (rigid and deformable A*).
Local reactive methods (sensing window + the same stage manager as GRL-SNAM):
:mod:`.potential_field`, :mod:`.cbf`, :mod:`.dwa`, run by :func:`.local.run_local`.
Deep-RL policies on the StageNav environment: :mod:`.deep_rl`.
Each is run as a method through :mod:`grlsnam.methods` (``grlsnam.methods.get(name)``).
"""
