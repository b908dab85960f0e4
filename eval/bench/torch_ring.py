"""The ring step written plainly in torch (eager, autograd) — the benchmark's comparison only.

Same math as the Warp kernels (energies of ``warp_kernels.ring_energy``, forces as autograd
gradients, friction mapped by virtual work, the same symplectic Euler step), so that the
speed comparison of ``eval.bench.kernels`` is like for like. Training and navigation never
use it: the physics of record is Warp's.
"""

from __future__ import annotations

import math

import torch

from grlsnam import physics as ph


def torch_obstacles(world: ph.RingWorld) -> torch.Tensor:
    """(B, N, 4) tensor of a world's circles with a validity flag for the padded slots."""
    import numpy as np

    n = world.n_max
    valid = (np.arange(n)[None, :] < world.obs_count.numpy()[:, None]).astype(np.float64)
    return torch.tensor(np.concatenate([world.obs_center.numpy(), world.obs_radius.numpy()[..., None],
                                        valid[..., None]], -1))


class TorchRing:
    def __init__(self, model: ph.RingModel, dtype=torch.float64):
        p = model.params
        self.p, self.dtype = p, dtype
        self.W = torch.tensor(model.dense_basis(model.weights), dtype=dtype)
        self.dW = torch.tensor(model.dense_basis(model.dweights), dtype=dtype)
        self.ddW = torch.tensor(model.dense_basis(model.ddweights), dtype=dtype)
        self.rest = torch.tensor(model.rest_np, dtype=dtype)
        self.l_ref = torch.tensor(model.l_ref_np, dtype=dtype)
        self.kappa_ref = torch.tensor(model.kappa_ref_np, dtype=dtype)
        self.a_ref = model.a_ref

    @staticmethod
    def rotate(theta, v):
        c, s = torch.cos(theta)[:, None], torch.sin(theta)[:, None]
        return torch.stack([c * v[..., 0] - s * v[..., 1], s * v[..., 0] + c * v[..., 1]], -1)

    def barrier(self, d):
        dhat, dc = self.p.dhat, self.p.barrier_dc * self.p.dhat
        ds = torch.clamp(d, min=dc, max=dhat)
        b = -(ds - dhat) ** 2 * torch.log(ds / dhat)
        db = (dhat - ds) * (2 * torch.log(ds / dhat) - dhat / ds + 1)
        bdc = -(dc - dhat) ** 2 * math.log(dc / dhat)
        gdc = (dhat - dc) * (2 * math.log(dc / dhat) - dhat / dc + 1)
        hdc = -(2 * math.log(dc / dhat) - dhat / dc + 1) + (dhat - dc) * (2 / dc + dhat / dc**2)
        e = d - dc
        b = torch.where(d < dc, bdc + gdc * e + 0.5 * hdc * e * e, torch.where(d >= dhat, torch.zeros_like(d), b))
        db = torch.where(d < dc, gdc + hdc * e, torch.where(d >= dhat, torch.zeros_like(d), db))
        return b, db

    def geometry(self, center, theta, scale, psi):
        pts = self.rest[None] + psi
        a, a1, a2 = self.W @ pts, self.dW @ pts, self.ddW @ pts
        rel = self.rotate(theta, a) * scale[:, None, None]
        return a, a1, a2, rel, center[:, None, :] + rel, self.rotate(theta, a1) * scale[:, None, None]

    def potential(self, center, theta, scale, psi, obs, alpha, goal, beta, lam):
        """R(q) per robot. ``obs`` (B, N, 4): cx, cy, r and a 0/1 validity flag (padding)."""
        p = self.p
        k = self.W.shape[0]
        a, a1, a2, rel, x, xt = self.geometry(center, theta, scale, psi)
        diff = x[:, :, None, :] - obs[:, None, :, :2]
        dist = torch.linalg.norm(diff, dim=-1)
        d = dist - obs[:, None, :, 2]
        valid = obs[:, None, :, 3] > 0
        b, db = self.barrier(d)
        b = torch.where(valid, b, torch.zeros_like(b))
        db = torch.where(valid, db, torch.zeros_like(db))
        length = torch.linalg.norm(xt, dim=-1)
        u_barrier = (length / k * (alpha[:, None, :] * b).sum(-1)).sum(-1)
        floor = math.exp(-p.soft_kappa * p.soft_dcap)
        term = torch.exp(-p.soft_kappa * torch.clamp(d, min=-p.soft_dclip)) - floor
        soft = torch.where(valid & (d < p.soft_dcap), term, torch.zeros_like(d)).sum((1, 2)) + floor
        dsoft = -torch.log(soft) / p.soft_kappa
        target = (p.area_alpha + (1 - p.area_alpha) * torch.tanh(p.area_beta * torch.clamp(dsoft, min=0))) * self.a_ref
        an = torch.roll(x, -1, dims=1)
        area = 0.5 * (x[..., 0] * an[..., 1] - x[..., 1] * an[..., 0]).sum(-1)
        u_bulk = 0.5 * p.k_bulk * (area - target) ** 2
        la1 = torch.linalg.norm(a1, dim=-1)
        kappa = (a1[..., 0] * a2[..., 1] - a1[..., 1] * a2[..., 0]) / la1**3
        e_smooth = ((kappa - self.kappa_ref) ** 2).sum(-1) / k
        e_stretch = ((la1 - self.l_ref) ** 2).sum(-1) / k
        e_target = (psi**2).sum((1, 2)) / psi.shape[1]
        e_goal = ((center - goal) ** 2).sum(-1)
        if p.goal_huber > 0:
            r = torch.sqrt(e_goal)
            e_goal = torch.where(r <= p.goal_huber, e_goal, 2 * p.goal_huber * r - p.goal_huber**2)
        e_obj = u_bulk + p.k_smooth * e_smooth + p.k_stretch * e_stretch + p.k_target * e_target
        aux = dict(x=x, rel=rel, diff=diff, dist=dist, db=db, length=length)
        return beta * e_goal + u_barrier + lam * e_obj, aux

    def step(self, state: dict, obs, alpha, goal, beta, lam, mu, port, create_graph: bool):
        """One symplectic Euler step; ``state`` holds tensors (center, theta, scale, psi, p_*)."""
        p = self.p
        q = [state[k] if state[k].requires_grad else state[k].detach().requires_grad_() for k in ("center", "theta", "scale", "psi")]
        pot, aux = self.potential(*q, obs, alpha, goal, beta, lam)
        grads = torch.autograd.grad(pot.sum(), q, create_graph=create_graph, retain_graph=True)
        # contact friction per sample, mapped to the coordinates by virtual work
        x = aux["x"]
        vel = (state["p_center"][:, None] / p.mass_center
               + torch.stack([-aux["rel"][..., 1], aux["rel"][..., 0]], -1) * (state["p_theta"] / p.inertia)[:, None, None]
               + aux["rel"] * (state["p_scale"] / (p.mass_scale * q[2]))[:, None, None]
               + self.rotate(q[1], self.W @ state["p_psi"]) * (q[2] / p.mass_shape)[:, None, None])
        nrm = aux["diff"] / torch.clamp(aux["dist"], min=1e-12)[..., None]
        vt = vel[:, :, None, :] - nrm * (vel[:, :, None, :] * nrm).sum(-1, keepdim=True)
        press = (alpha[:, None, :] * aux["db"]).abs()[..., None]
        fric = -(p.contact_mu / self.W.shape[0]) * aux["length"][..., None] * (vt * press).sum(2)
        fq = torch.autograd.grad(x, q, grad_outputs=fric, create_graph=create_graph, allow_unused=True)
        f = [-g + (fg if fg is not None else 0) for g, fg in zip(grads, fq)]
        dt = p.dt
        po = state["p_center"] + dt * (f[0] - state["p_center"] * ((p.gamma_center + mu) / p.mass_center)[:, None] + port)
        pth = state["p_theta"] + dt * (f[1] - p.gamma_theta * state["p_theta"] / p.inertia)
        ps = state["p_scale"] + dt * (f[2] - p.gamma_scale * state["p_scale"] / p.mass_scale)
        ppsi = state["p_psi"] + dt * (f[3] - state["p_psi"] * (p.gamma_shape / p.mass_shape))
        s_raw = q[2] + dt * ps / p.mass_scale
        s_new = torch.clamp(s_raw, p.s_min, p.s_max)
        ps = torch.where(((s_raw < p.s_min) & (ps < 0)) | ((s_raw > p.s_max) & (ps > 0)), torch.zeros_like(ps), ps)
        return dict(center=q[0] + dt * po / p.mass_center, theta=q[1] + dt * pth / p.inertia, scale=s_new,
                    psi=q[3] + dt * ppsi / p.mass_shape, p_center=po, p_theta=pth, p_scale=ps, p_psi=ppsi)
