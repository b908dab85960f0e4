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
