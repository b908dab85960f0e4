"""Scalar/vector type registry and the layout of the model-constant array.

All ring constants that a kernel needs travel in one 1-D ``model`` array (indices below),
so a kernel has few arguments and the same kernels serve float32 and float64.
"""

import warp as wp

SCALAR_TYPES = (wp.float32, wp.float64)
VEC2 = {wp.float32: wp.vec2, wp.float64: wp.vec2d}
# a sample's contact sums packed in one vector (energy, grad x y, soft, soft grad x y, friction x y)
CONTACT_VEC = {T: wp.types.vector(length=8, dtype=T) for T in SCALAR_TYPES}

# indices into the model-constant array
DHAT = wp.constant(0)          # barrier activation distance d_hat (eq. 39)
K_BULK = wp.constant(1)        # bulk stiffness (eq. 40)
AREA_ALPHA = wp.constant(2)    # alpha of A_target (eq. 41)
AREA_BETA = wp.constant(3)     # beta of A_target (eq. 41)
A_REF = wp.constant(4)         # enclosed area of the undeformed ring at s = 1
K_SMOOTH = wp.constant(5)      # smoothness weight (eq. 57)
K_STRETCH = wp.constant(6)     # stretching weight (eq. 58)
K_TARGET = wp.constant(7)      # target-shape weight (eq. 59)
SOFT_KAPPA = wp.constant(8)    # sharpness of the soft minimum clearance
SOFT_DCLIP = wp.constant(9)    # distances below -SOFT_DCLIP are clipped (overflow guard)
SOFT_DCAP = wp.constant(10)    # floor term: soft clearance never exceeds SOFT_DCAP
M_O = wp.constant(11)          # translational mass
INERTIA = wp.constant(12)      # rotational inertia
M_S = wp.constant(13)          # scale mass
M_PSI = wp.constant(14)        # mass of one shape offset (per control point)
GAMMA_O = wp.constant(15)      # damping of the centre
GAMMA_TH = wp.constant(16)     # damping of the orientation
GAMMA_S = wp.constant(17)      # damping of the scale
GAMMA_PSI = wp.constant(18)    # damping of the shape offsets
CONTACT_MU = wp.constant(19)   # contact friction coefficient (Algorithm 1 line 10)
DT = wp.constant(20)           # time step tau
S_MIN = wp.constant(21)        # scale lower bound
S_MAX = wp.constant(22)        # scale upper bound
BARRIER_DC = wp.constant(23)   # barrier continuation starts at d_c = BARRIER_DC * d_hat
GOAL_HUBER = wp.constant(24)   # goal attraction is quadratic within this distance, linear beyond (<= 0: quadratic)
GOAL_PER_SAMPLE = wp.constant(25)  # 1: E_goal = sum_j w_j E(X_j - x_g) on the samples (Algorithm 1 line 9); 0: on the centre
N_MODEL = 26

MODEL_FIELDS = (
    "dhat", "k_bulk", "area_alpha", "area_beta", "a_ref", "k_smooth", "k_stretch",
    "k_target", "soft_kappa", "soft_dclip", "soft_dcap", "mass_center", "inertia",
    "mass_scale", "mass_shape", "gamma_center", "gamma_theta", "gamma_scale",
    "gamma_shape", "contact_mu", "dt", "s_min", "s_max", "barrier_dc", "goal_huber", "goal_per_sample",
)
assert len(MODEL_FIELDS) == N_MODEL


def signature(codes, scalar):
    """Concrete argument types for ``wp.overload`` from short codes.

    Codes: ``T`` scalar, ``V`` vec2, ``S`` packed contact sums, ``i`` int32, ``aT``/``aV``/``ai``
    1-D arrays, ``a2T``/``a2V``/``a2S``/``a2i`` 2-D arrays, ``a3T`` 3-D array.
    """
    vec = VEC2[scalar]
    base = {"T": scalar, "V": vec, "S": CONTACT_VEC[scalar], "i": wp.int32}
    out = []
    for c in codes:
        if c in base:
            out.append(base[c])
            continue
        ndim = int(c[1]) if c[1].isdigit() else 1
        out.append(wp.array(dtype=base[c[-1]], ndim=ndim))
    return out


_CODES = {}


def overload_all(kernel, codes):
    """Instantiate ``kernel`` for every scalar type in :data:`SCALAR_TYPES`."""
    for scalar in SCALAR_TYPES:
        wp.overload(kernel, signature(codes, scalar))
    _CODES[kernel.key] = codes
    return kernel


def concrete(kernel, scalar):
    """The concrete overload of a generic kernel for ``scalar``; launching it skips Warp's
    per-launch overload inference (a large share of a CPU launch's cost)."""
    return kernel.get_overload(signature(_CODES[kernel.key], scalar))

# columns of the per-robot energy report written by ring_energy_kernel
E_GOAL = wp.constant(0)        # Huber ||c - x_g||^2 (unweighted, eq. 45 / 62)
U_BARRIER = wp.constant(1)     # sum_j w_j l_j sum_k alpha_k b(d_jk) (eq. 38, alpha-weighted)
U_BULK = wp.constant(2)        # k_bulk/2 (A - A_target)^2 (eq. 40)
E_SMOOTH = wp.constant(3)      # sum_j w_j (kappa_j - kappa_ref_j)^2 (eq. 57)
E_STRETCH = wp.constant(4)     # sum_j w_j (l_j - l_ref_j)^2 (eq. 58)
E_TARGET = wp.constant(5)      # mean_i ||psi_i||^2 (eq. 59, shape part)
KINETIC = wp.constant(6)       # 1/2 p^T M^-1 p
POTENTIAL = wp.constant(7)     # R(q) = beta E_goal + U_barrier + lambda E_obj
HAMILTONIAN = wp.constant(8)   # KINETIC + POTENTIAL
D_SOFT = wp.constant(9)        # soft minimum clearance used by A_target
AREA = wp.constant(10)         # enclosed area (shoelace over the samples)
N_ENERGY = 11
ENERGY_FIELDS = (
    "goal", "barrier", "bulk", "smooth", "stretch", "target", "kinetic", "potential",
    "hamiltonian", "soft_clearance", "area",
)
assert len(ENERGY_FIELDS) == N_ENERGY
