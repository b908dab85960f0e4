"""Scalar/vector type registry, the ring's constants and the kernels' argument structs.

All ring constants that a kernel needs travel in one ``model`` struct of scalars, and the arrays
that travel together in one ``wp.struct`` each (geometry, a configuration, controls, world,
sums, per-sample buffers; declared once below), so a kernel has few arguments and the same kernels
serve float32 and float64.
"""

import warp as wp

SCALAR_TYPES = (wp.float32, wp.float64)
VEC2 = {wp.float32: wp.vec2, wp.float64: wp.vec2d}
# a sample's contact sums packed in one vector (energy, grad x y, soft, soft grad x y, friction x y)
CONTACT_VEC = {T: wp.types.vector(length=8, dtype=T) for T in SCALAR_TYPES}

# the ring's constants, one struct of scalars (``model.dt`` in a kernel); grlsnam.physics fills it
# from RingParams (the meaning of each: grlsnam/robot.py and docs/physics.md)
MODEL_FIELDS = (
    "dhat",             # barrier activation distance d_hat (eq. 39)
    "k_bulk",           # bulk stiffness (eq. 40)
    "area_alpha",       # alpha of A_target (eq. 41)
    "area_beta",        # beta of A_target (eq. 41)
    "a_ref",            # enclosed area of the undeformed ring at s = 1
    "k_smooth",         # smoothness weight (eq. 57)
    "k_stretch",        # stretching weight (eq. 58)
    "k_target",         # target-shape weight (eq. 59)
    "soft_kappa",       # sharpness of the soft minimum clearance
    "soft_dclip",       # distances below -soft_dclip are clipped (overflow guard)
    "soft_dcap",        # floor term: soft clearance never exceeds soft_dcap
    "mass_center",      # translational mass
    "inertia",          # rotational inertia
    "mass_scale",       # scale mass
    "mass_shape",       # mass of one shape offset (per control point)
    "gamma_center",     # damping of the centre
    "gamma_theta",      # damping of the orientation
    "gamma_scale",      # damping of the scale
    "gamma_shape",      # damping of the shape offsets
    "contact_mu",       # contact friction coefficient (Algorithm 1 line 10)
    "dt",               # time step tau
    "s_min",            # scale lower bound
    "s_max",            # scale upper bound
    "barrier_dc",       # barrier continuation starts at d_c = barrier_dc * d_hat
    "goal_huber",       # goal attraction is quadratic within this distance, linear beyond (<= 0: quadratic)
    "goal_per_sample",  # 1: E_goal = sum_j w_j E(X_j - x_g) on the samples (Algorithm 1 line 9); 0: on the centre
    "safe_step",        # 1: every step cut by conservative advancement (warp_kernels.conservative_advance); 0: plain
)


def _array_type(code, scalar):
    """The Warp type of one short code (see :func:`signature`)."""
    base = {"T": scalar, "V": VEC2[scalar], "S": CONTACT_VEC[scalar], "i": wp.int32}
    if code in base:
        return base[code]
    ndim = int(code[1]) if code[1].isdigit() else 1
    return wp.array(dtype=base[code[-1]], ndim=ndim)


def signature(codes, scalar):
    """Concrete argument types for ``wp.overload`` from short codes.

    Codes: ``T`` scalar, ``V`` vec2, ``S`` packed contact sums, ``i`` int32, ``aT``/``aV``/``ai``
    1-D arrays, ``a2T``/``a2V``/``a2S``/``a2i`` 2-D arrays, ``a3T`` 3-D array; the name of a
    struct declared with :func:`declare_struct` is that struct in ``scalar``.
    """
    return [STRUCTS[c][scalar] if c in STRUCTS else _array_type(c, scalar) for c in codes]


# ----------------------------------------------------------------------- kernel argument structs
# Arrays that travel together are one ``wp.struct`` argument (a kernel reads ``q.theta[b]``), declared
# once here as (field, type code) pairs and built for each scalar type. Warp's Tape differentiates
# through their array fields (``Tape.get_adjoint`` mirrors a struct with its fields' gradients), with
# one exception that decides what stays a plain argument: inside a function with a hand-written
# adjoint (``wp.func_grad``), ``wp.adjoint`` of a struct's array field is empty, so ``alpha``, whose
# gradient the contact loop's adjoint writes, is passed on its own.
STRUCTS = {}   # struct name -> {scalar type: Warp struct}
FIELDS = {}    # struct name -> its field names, in order


def declare_struct(name: str, fields, doc: str = ""):
    """A Warp struct of ``fields`` ((name, type code) pairs) for every scalar type in
    :data:`SCALAR_TYPES`; its name is the type code that kernel declarations use."""
    STRUCTS[name] = {}
    FIELDS[name] = tuple(n for n, _ in fields)
    for scalar in SCALAR_TYPES:
        annotations = {n: _array_type(c, scalar) for n, c in fields}
        cls = type(f"{name}_{scalar.__name__}", (), {"__annotations__": annotations, "__module__": __name__,
                                                   "__doc__": doc})
        STRUCTS[name][scalar] = wp.struct(cls)
    return name


def scalar_of(dtype):
    """The scalar type of a Warp scalar or vector dtype."""
    return dtype if dtype in SCALAR_TYPES else dtype._wp_scalar_type_


def make_struct(name: str, source, prefix: str = "", scalar=None):
    """An instance of struct ``name`` whose fields are ``source``'s attributes ``prefix + field``.
    Array fields hold the arrays themselves, not copies (write new values into them, never rebind
    them); scalar fields are copied by value and need ``scalar`` (else it is the arrays' type)."""
    values = {n: getattr(source, prefix + n) for n in FIELDS[name]}
    if scalar is None:
        arrays = [v for v in values.values() if isinstance(v, wp.array) and v.dtype is not wp.int32]
        if not arrays:
            raise TypeError(f"struct {name}: no array field to take the scalar type from; pass scalar=")
        scalar = scalar_of(arrays[0].dtype)
    out = STRUCTS[name][scalar]()
    for n, v in values.items():
        setattr(out, n, v)
    return out


def struct_arrays(value) -> list:
    """The arrays of a launch argument: itself for an array, a struct instance's array fields."""
    if isinstance(value, wp.array):
        return [value]
    if hasattr(value, "_cls") and hasattr(value._cls, "vars"):
        return [a for n in value._cls.vars for a in struct_arrays(getattr(value, n))]
    return []


MODEL = declare_struct("Model", tuple((n, "T") for n in MODEL_FIELDS), "The ring's constants (MODEL_FIELDS).")
GEOMETRY = declare_struct("Geometry", (("rest", "aV"), ("weights", "a2T"), ("dweights", "a2T"), ("ddweights", "a2T"),
                                       ("first", "ai"), ("l_ref", "aT"), ("kappa_ref", "aT")),
                          "Rest control points P0, the (K x 4) basis tables and first indices, rest lengths and "
                          "curvatures.")
COORDS = declare_struct("Coords", (("center", "aV"), ("theta", "aT"), ("scale", "aT"), ("psi", "a2V")),
                        "B robots' (o, theta, s, psi): a configuration q, its momenta p or its generalized forces.")
CONTROLS = declare_struct("Controls", (("goal", "aV"), ("beta", "aT"), ("lam", "aT"), ("alpha_raster", "aT"),
                                       ("mu", "aT"), ("port", "aV"), ("active", "ai")),
                          "Per-robot x_g, beta, lambda, alpha of the raster, mu, u_f and the active flag (eq. 45/46).")
WORLD = declare_struct("World", (("obs_center", "a2V"), ("obs_radius", "a2T"), ("obs_count", "ai"), ("sdf", "a3T"),
                                 ("raster_id", "ai"), ("raster_origin", "aV"), ("raster_res", "aT")),
                       "Each robot's padded circles with their count, and the raster SDF stack with each "
                       "robot's raster.")
SUMS = declare_struct("Sums", tuple((n, "aT") for n in ("area", "soft_sum", "u_barrier", "e_smooth", "e_stretch",
                                                        "e_goal_samples")),
                      "Per-robot accumulated totals: area A, soft-clearance sum S and the energy report's sums.")
SAMPLES = declare_struct("Samples", tuple((n, "a2V") for n in ("rel", "tangent", "f_direct", "f_tangent", "g_area",
                                                               "g_soft", "g_a1", "g_a2")),
                         "Per-sample X_j - o, X'_j, forces on X_j and X'_j, dA/dX_j, dS_j/dX_j and shape gradients.")

_CODES = {}
ARGUMENTS = {}   # kernel key -> its declared argument names (the test compares them with the kernels)


def kernel_parameters(kernel) -> list:
    """The parameter names of a kernel's Python function."""
    import inspect
    return list(inspect.signature(kernel.func).parameters)


def overload_all(kernel, *pairs):
    """Instantiate ``kernel`` for every scalar type in :data:`SCALAR_TYPES` from its declared
    arguments ((name, type code) pairs, a struct's name as its code); refuses a declaration whose
    names differ from the kernel's parameters."""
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
