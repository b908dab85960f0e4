"""IPC barrier b(d) (eq. 39): closed form, limits, monotonicity, finiteness everywhere."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from grlsnam.physics import ipc_barrier

DHAT = 0.5
DC = 0.01 * DHAT


def closed_form_grad(d, dhat=DHAT):
    return (dhat - d) * (2 * np.log(d / dhat) - dhat / d + 1)


@settings(max_examples=60, deadline=None)
@given(st.floats(min_value=DC, max_value=DHAT * 0.999))
def test_derivative_matches_closed_form(d):
    _, db = ipc_barrier(np.array([d]), DHAT)
    assert np.isclose(db[0], closed_form_grad(d), rtol=1e-10, atol=1e-12)


@settings(max_examples=60, deadline=None)
@given(st.floats(min_value=1e-4, max_value=DHAT * 0.998), st.floats(min_value=1e-4, max_value=0.2))
def test_nonnegative_and_decreasing_inside(d, step):
    d2 = min(d + step, DHAT)
    b, db = ipc_barrier(np.array([d, d2]), DHAT)
    assert b[0] >= 0 and b[1] >= 0
    assert b[0] > b[1]
    assert db[0] < 0


def test_vanishes_at_dhat_and_beyond():
    b, db = ipc_barrier(np.array([DHAT - 1e-7, DHAT, DHAT + 0.1, 5.0]), DHAT)
    assert abs(b[0]) < 1e-12 and abs(db[0]) < 1e-6
    assert np.all(b[1:] == 0) and np.all(db[1:] == 0)


def test_finite_and_continuous_for_penetration():
    d = np.array([-1e3, -10.0, -0.5, -1e-9, 0.0, 1e-12, DC * 0.5])
    b, db = ipc_barrier(d, DHAT)
    assert np.all(np.isfinite(b)) and np.all(np.isfinite(db))
    assert np.all(np.diff(b) < 0), "barrier keeps decreasing as penetration shrinks"
    # C1 continuity at the continuation point d_c
    lo, hi = ipc_barrier(np.array([DC - 1e-9, DC + 1e-9]), DHAT)
    assert abs(lo[0] - lo[1]) < 1e-6 * abs(lo[0])
    assert abs(hi[0] - hi[1]) < 1e-5 * abs(hi[0])


def test_derivative_is_finite_difference_of_energy():
    d = np.concatenate([np.linspace(-0.2, DC * 0.9, 5), np.linspace(DC * 1.1, DHAT * 0.99, 20)])
    eps = 1e-7
    bp, _ = ipc_barrier(d + eps)
    bm, _ = ipc_barrier(d - eps)
    _, db = ipc_barrier(d)
    assert np.allclose(db, (bp - bm) / (2 * eps), rtol=1e-6, atol=1e-6)


# ----------------------------------------------------------------------------- one barrier, three derivatives

import warp as wp  # noqa: E402

import warp_kernels.ipc_barrier as wb  # noqa: E402


@wp.kernel
def _barrier_terms_kernel(d: wp.array(dtype=wp.float64), dhat: wp.float64, dc: wp.float64,
                          out: wp.array2d(dtype=wp.float64)):
    """Columns: b, b', b'' of ipc_barrier_grad_hess, then ipc_barrier, ipc_barrier_grad and
    ipc_barrier_and_grad (the selections of it)."""
    i = wp.tid()
    b, g, h = wb.ipc_barrier_grad_hess(d[i], dhat, dc)
    b2, g2 = wb.ipc_barrier_and_grad(d[i], dhat, dc)
    out[i, 0] = b
    out[i, 1] = g
    out[i, 2] = h
    out[i, 3] = wb.ipc_barrier(d[i], dhat, dc)
    out[i, 4] = wb.ipc_barrier_grad(d[i], dhat, dc)
    out[i, 5] = b2
    out[i, 6] = g2


def _barrier_terms(d, dhat=DHAT, dc=DC):
    d = np.asarray(d, dtype=np.float64)
    out = wp.zeros((len(d), 7), dtype=wp.float64)
    wp.launch(_barrier_terms_kernel, dim=len(d), inputs=[wp.array(d, dtype=wp.float64), dhat, dc], outputs=[out])
    return out.numpy()


def _range_across_both_kinks():
    """d over the three regimes (d < d_c, d_c <= d < d_hat, d >= d_hat), dense on both sides of d_c
    and of d_hat (never within the difference step of either: b''' jumps there)."""
    near = np.array([1e-3, 3e-3, 1e-2, 3e-2, 0.1, 0.3])
    return np.concatenate([
        np.linspace(-0.3, -1e-3, 7), [0.0, 1e-3, 2e-3],        # penetration and the continuation
        DC - DC * near, DC + DC * near,                          # both sides of d_c
        np.linspace(1.5 * DC, DHAT * 0.9, 15),                   # the log branch
        DHAT - DHAT * near, DHAT + DHAT * near, [1.0, 5.0],      # both sides of d_hat
    ])


def test_selections_are_the_one_barrier():
    """ipc_barrier, ipc_barrier_grad and ipc_barrier_and_grad are ipc_barrier_grad_hess's values,
    bit for bit, and the numpy API gives the same."""
    d = _range_across_both_kinks()
    t = _barrier_terms(d)
    assert np.array_equal(t[:, 3], t[:, 0]) and np.array_equal(t[:, 5], t[:, 0])
    assert np.array_equal(t[:, 4], t[:, 1]) and np.array_equal(t[:, 6], t[:, 1])
    b, db = ipc_barrier(d, DHAT)
    assert np.array_equal(b, t[:, 0]) and np.array_equal(db, t[:, 1])
    assert np.all(t[d >= DHAT, :3] == 0)


def test_derivatives_are_central_differences_of_each_other():
    """b' is the central difference of b and b'' that of b' (float64), in all three regimes."""
    d = _range_across_both_kinks()
    eps = 1e-7 * np.maximum(np.abs(d), 1e-3)     # well inside each point's distance to a kink
    t, tp, tm = _barrier_terms(d), _barrier_terms(d + eps), _barrier_terms(d - eps)
    for col, name in ((1, "b'"), (2, "b''")):
        fd = (tp[:, col - 1] - tm[:, col - 1]) / (2 * eps)
        scale = np.maximum(np.abs(t[:, col]), 1e-3 * np.abs(t[:, col]).max())
        err = np.abs(fd - t[:, col]) / scale
        assert err.max() < 1e-6, (name, d[err.argmax()], err.max())
    for regime in (d < DC, (d >= DC) & (d < DHAT), d >= DHAT):   # each regime is checked
        assert regime.sum() >= 3


# ----------------------------------------------------------------------------- the benchmark's torch twin


def test_torch_twin_barrier_is_the_kernel_barrier():
    """eval.bench.torch_ring's barrier (value, its explicit b' and its autograd derivative) equals
    the Warp kernel's b and b' in float64, continuation below d_c included."""
    torch = __import__("pytest").importorskip("torch")
    from eval.bench.torch_ring import TorchRing
    from grlsnam import physics as ph

    for params in (ph.RingParams(), ph.RingParams(dhat=0.3, barrier_dc=0.05)):
        dhat, dc = params.dhat, params.barrier_dc * params.dhat
        d = np.concatenate([np.linspace(-1.0, 0.0, 21), np.geomspace(1e-6, dc, 20), np.linspace(dc, 0.999 * dhat, 40),
                            [np.nextafter(dc, 0.0), dhat, dhat + 1e-9, 1.5 * dhat, 3.0]])
        twin = TorchRing(ph.RingModel(params, wp.float64))
        dt = torch.tensor(d, dtype=torch.float64, requires_grad=True)
        b_t, db_t = twin.barrier(dt)
        (auto,) = torch.autograd.grad(b_t.sum(), dt)
        b_w, db_w = ph.ipc_barrier(d, dhat, params.barrier_dc)
        assert np.all(b_w[d < dhat] > 0) and np.all(db_w[d < dhat] < 0)
        np.testing.assert_allclose(b_t.detach().numpy(), b_w, rtol=1e-12, atol=0)
        np.testing.assert_allclose(db_t.detach().numpy(), db_w, rtol=1e-12, atol=0)
        np.testing.assert_allclose(auto.numpy(), db_w, rtol=1e-12, atol=0)
