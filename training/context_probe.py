"""How a meta-policy's proposal answers its context (issue 27's two context tests), on a probe scene.

    python -m training.context_probe [--policy learned] [--policy best-constant] [--policy PATH ...] [--json OUT]

The probe: the ring at rest scale at the origin, moving at 0.3 m/s towards a stage exit 2 m ahead,
one fixed circle (radius 0.2 m) behind it to one side, and one *probe* circle (radius 0.15 m) 25°
off the heading. Printed per policy:

* the probe circle's alpha as its gap to the ring at rest (token surface distance minus the rest
  radius) goes through ``GAPS`` (0.1 m to 1 m), with the span max/min;
* mu (and beta) at the sensing-noise levels ``SIGMAS`` the robot is told, the probe at 0.3 m.

A context-free policy (E.2, the best constant) gives one alpha at every gap and one mu at every
sigma; tests/test_meta_policy_net.py holds the shipped network to a stated span on both.
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

GAPS = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.8, 1.0)     # m, probe circle surface to the ring at rest
SIGMAS = (0.0, 0.05, 0.10)                          # the Table 6 levels' sensing noise
PROBE_ANGLE = np.deg2rad(25.0)
PROBE_RADIUS, OTHER = 0.15, (-0.5, -0.9, 0.2)       # the fixed circle: x, y, radius
VELOCITY, GOAL = (0.3, 0.0), (2.0, 0.0)


def probe_tokens(gap: float, sigma: float = 0.0, rest_radius: float | None = None):
    """The probe scene's tokens (``grlsnam.navigation.meta_policy.build_tokens``) with the probe
    circle ``gap`` metres from the ring at rest; its token is the nearest circle's exactly when it
    is nearer than the fixed one, so its index is returned as well."""
    from grlsnam.navigation.meta_policy import build_tokens
    from grlsnam.robot import RingParams

    r0 = RingParams().rest_radius if rest_radius is None else rest_radius
    reach = r0 + gap + PROBE_RADIUS
    circles = np.array([[reach * np.cos(PROBE_ANGLE), reach * np.sin(PROBE_ANGLE), PROBE_RADIUS], OTHER])
    tok = build_tokens((0.0, 0.0), VELOCITY, 1.0, 0.0, GOAL, circles, noise_sigma=sigma)
    return tok, int(np.flatnonzero(tok.circle_order == 0)[0])   # no walls: circle tokens only


def response(policy) -> dict:
    """alpha of the probe circle by gap, and (beta, mu) by sigma, for a :class:`MetaPolicy`."""
    alpha = []
    for g in GAPS:
        tok, i = probe_tokens(g)
        alpha.append(float(policy.propose(tok).alpha[i]))
    by_sigma = []
    for s in SIGMAS:
        p = policy.propose(probe_tokens(0.3, s)[0])
        by_sigma.append({"sigma": s, "mu": float(p.mu), "beta": float(p.beta)})
    mus = [r["mu"] for r in by_sigma]
    return {"alpha_by_gap": dict(zip((f"{g:g}" for g in GAPS), alpha)), "alpha_span": max(alpha) / min(alpha),
            "by_sigma": by_sigma, "mu_rise": mus[-1] - mus[0]}


def main(argv=None) -> int:
    from grlsnam import jsonio
    from grlsnam.errors import GrlsnamInputError
    from grlsnam.learning.choice import load_meta_policy, meta_policy_path

    ap = argparse.ArgumentParser(description="How a meta-policy's alpha answers an obstacle's distance and its mu "
                                             "the sensing-noise level, on a probe scene.")
    ap.add_argument("--policy", action="append", help="constant, learned, best-constant or a checkpoint (repeatable; "
                                                      "default: learned and best-constant)")
    ap.add_argument("--json", help="also write the result here")
    a = ap.parse_args(argv)
    out = {}
    try:
        for name in a.policy or ["learned", "best-constant"]:
            out[name] = response(load_meta_policy(meta_policy_path(name, "--policy")))
    except GrlsnamInputError as exc:
        print(f"training.context_probe: error: {exc}", file=sys.stderr)
        return 2
    for name, r in out.items():
        print(f"{name}: alpha by gap " + ", ".join(f"{g} m {v:.2f}" for g, v in r["alpha_by_gap"].items())
              + f" (max/min {r['alpha_span']:.2f}); mu by sigma "
              + ", ".join(f"{x['sigma']:g}: {x['mu']:.3f}" for x in r["by_sigma"]) + f" (rise {r['mu_rise']:+.3f})")
    if a.json:
        jsonio.write(a.json, out, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
