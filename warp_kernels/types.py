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


# ----------------------------------------------------------------------- kernel argument groups
# Every kernel's arguments are declared once as (name, type code) pairs, mostly in these shared
# groups; overload_all checks the names against the kernel's own parameters (two same-typed arrays
# swapped fail at import), its type codes come from the same pairs, and grlsnam.physics builds
# its launch lists from the names (``gather``).
MODEL = (("model", "aT"),)
BASIS = (("weights", "a2T"), ("dweights", "a2T"), ("ddweights", "a2T"), ("first", "ai"))
GEOMETRY = (("rest", "aV"),) + BASIS + (("l_ref", "aT"), ("kappa_ref", "aT"))
CONFIG = (("center", "aV"), ("theta", "aT"), ("scale", "aT"), ("psi", "a2V"))          # q = (o, theta, s, psi)
MOMENTA = (("p_center", "aV"), ("p_theta", "aT"), ("p_scale", "aT"), ("p_psi", "a2V"))
STATE = CONFIG + MOMENTA
CIRCLES = (("obs_center", "a2V"), ("obs_radius", "a2T"), ("obs_count", "ai"))
RASTER = (("sdf", "a3T"), ("raster_id", "ai"), ("raster_origin", "aV"), ("raster_res", "aT"))
WORLD = CIRCLES + (("alpha", "a2T"), ("alpha_raster", "aT")) + RASTER                  # obstacles and their alpha
SUMS = (("area", "aT"), ("soft_sum", "aT"), ("u_barrier", "aT"), ("e_smooth", "aT"), ("e_stretch", "aT"),
        ("e_goal_samples", "aT"))
SAMPLES = tuple((n, "a2V") for n in ("rel", "tangent", "f_direct", "f_tangent", "g_area", "g_soft", "g_a1", "g_a2"))
FORCES = (("f_center", "aV"), ("f_theta", "aT"), ("f_scale", "aT"), ("f_psi", "a2V"))


def suffixed(group, suffix: str):
    """The same group with ``suffix`` on every name (an output copy of a state)."""
    return tuple((n + suffix, c) for n, c in group)


def names(*parts) -> list:
    """The argument names of groups and single (name, code) pairs, flattened in order."""
    return [n for n, _ in _flatten(parts)]


def _flatten(parts):
    out = []
    for p in parts:
        out.extend([p] if isinstance(p[0], str) else p)
    return out


def gather(group, *sources) -> list:
    """The arrays named by ``group``, each from the first source that has an attribute of its name."""
    out = []
    for n in names(group):
        for src in sources:
            if hasattr(src, n):
                out.append(getattr(src, n))
                break
        else:
            raise AttributeError(f"no source has the kernel argument {n!r}")
    return out


_CODES = {}
ARGUMENTS = {}   # kernel key -> its declared argument names (the test compares them with the kernels)


def kernel_parameters(kernel) -> list:
    """The parameter names of a kernel's Python function."""
    import inspect
    return list(inspect.signature(kernel.func).parameters)


def overload_all(kernel, *parts):
    """Instantiate ``kernel`` for every scalar type in :data:`SCALAR_TYPES` from its declared
    arguments (groups and (name, code) pairs); refuses a declaration whose names differ from the
    kernel's parameters."""
    pairs = _flatten(parts)
    declared, codes = [n for n, _ in pairs], [c for _, c in pairs]
    actual = kernel_parameters(kernel)
    if declared != actual:
        raise TypeError(f"{kernel.key}: declared arguments {declared} differ from its parameters {actual}")
    for scalar in SCALAR_TYPES:
        wp.overload(kernel, signature(codes, scalar))
    _CODES[kernel.key] = codes
    ARGUMENTS[kernel.key] = declared
    return kernel


def concrete(kernel, scalar):
    """The concrete overload of a generic kernel for ``scalar``; launching it skips Warp's
    per-launch overload inference (a large share of a CPU launch's cost)."""
    return kernel.get_overload(signature(_CODES[kernel.key], scalar))

# columns of the per-robot energy report written by ring_energy_kernel
E_GOAL = wp.constant(0)        # Huber ||c - x_g||^2, or sum_j w_j of it at the samples with GOAL_PER_SAMPLE (unweighted, eq. 45 / 62)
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
