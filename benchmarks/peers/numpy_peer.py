"""NumPy peer: a Python loop over the time steps, each step vectorised over the B loops.

docs/method.md §1.4–§1.7 exactly (classical RK4 with u held and time-varying terms at t_k, t_k + dt/2,
t_k + dt; exact ZOH observer in esojax's increment form; rectangle-rule criteria; 100 Hz ẑ
record; divergence freezes a loop and gives +inf criteria), float64 throughout.

How it is made fast (struct-of-arrays, everything preallocated, 27 NumPy calls per M1D step):

- State lives in small *history buffers* of ``block`` steps (sized to stay in L2):
  ``XH (block+1, 9, B)`` rows ``[x1, x2, a1, v2, a2, v3, a3, v4, a4]`` (``v_i, a_i``: velocity and
  acceleration of RK4 stage i, so the stage derivatives ``K_i = [v_i, a_i]`` are one contiguous
  ``(4, 2B)`` block and the weighted stage sum is one BLAS ``dot``; ``a1`` also gives
  ``d_k = a1 - ĝ u_k``), ``ZH (block+1, 4, B)`` rows ``[e, ẑ1, ẑ2, ẑ3]`` (``e = y - ẑ1``) and
  ``UH (block, B)``. Step k reads row r and writes row r + 1 with ``out=`` ufuncs, so nothing is
  copied per step; the four criteria and the 100 Hz ẑ record are reduced from the buffers once
  per block.
- The observer update is one C ``einsum`` over the ``(3, 3, B)`` coefficients and the
  contiguous ``[e, ẑ1, ẑ2]`` rows, plus one add.
- M1D's acceleration does not read x1, so its RK4 stages carry only x2 (x1_{k+1} needs just the
  stage velocities): the dead stage-x1 work a compiler would drop is not written. NS needs them.
- Time-varying terms (M1D's d*, NS's sin(a1 t) and a2 cos(a3 t)) are evaluated for a whole
  input block at all half-step times in one vectorised pass; noise is drawn per input block
  (numpy Generator, standard normal truncated to [-3, 3] by rejection: the out-of-range draws
  are redrawn until none is left). Both are produced one input block ahead in a helper thread
  (NumPy releases the GIL in these kernels), overlapping them with the step loop on the second
  core; input blocks are large so that the helper seldom competes for the GIL.
- Every row view a step needs is built once; ufuncs get ``out`` positionally; B-wide constant
  rows instead of Python floats.
- The divergence test is one ``abs`` and one ``max`` per step; only once a loop has diverged do
  later steps pay two masked ``copyto`` calls that keep it frozen.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numpy as np

from benchmarks.peers import (
    DECIMATION,
    DIVERGENCE_BOUND,
    DT,
    NOISE_BOUND,
    RATE,
    check_inputs,
    eso_coefficients,
)

DEFAULT_BLOCK = 20  # steps per history block: its buffers (~1.9 MB at B = 2048) stay in L2
DEFAULT_INPUT_BLOCK = 200  # steps per block of noise / time-varying terms (helper thread)

# the C einsum without the Python wrapper's per-call dispatch (private; fall back if it moves)
_c_einsum = getattr(getattr(np, "_core", np).multiarray, "c_einsum", np.einsum)


def _truncated_normal(rng: np.random.Generator, out: np.ndarray) -> np.ndarray:
    """Fill ``out`` with i.i.d. N(0, 1) truncated to [-3, 3] (rejection: redraw the rejects)."""
    rng.standard_normal(out=out)
    flat = out.reshape(-1)
    bad = np.flatnonzero(np.abs(flat) > NOISE_BOUND)
    while bad.size:
        redraw = rng.standard_normal(bad.size)
        flat[bad] = redraw
        bad = bad[np.abs(redraw) > NOISE_BOUND]
    return out


class _M1DTerms:
    """d*(t) of M1D at the half-step times of an input block -> ``(R, B)``."""

    n_terms = 1

    def __init__(self, params):
        b2, b3, b4, b5, b6, b7 = (params[:, j] for j in range(1, 7))
        self.b2b3, self.b2b4, self.b2b6 = b2 * b3, b2 * b4, b2 * b6
        self.b5 = b5.copy()
        self.w = 2.0 * np.pi * b7  # saw(2π b5 (t-5)) is b5 (t-5) periods; sin(2π b7 (t-7.5))

    def __call__(self, t: np.ndarray, out: tuple[np.ndarray]) -> None:
        (d,) = out
        i1, i2, i3 = np.searchsorted(t, [2.5, 5.0, 7.5])  # first index with t >= boundary
        d[:i1] = 0.0
        d[i1:i2] = self.b2b3
        if i3 > i2:
            saw = d[i2:i3]
            np.multiply(t[i2:i3, None] - 5.0, self.b5, out=saw)  # cycles
            saw -= np.floor(saw)
            saw *= 2.0
            saw -= 1.0
            saw *= self.b2b4
            saw += self.b2b3
        if len(t) > i3:
            sine = d[i3:]
            np.multiply(t[i3:, None] - 7.5, self.w, out=sine)
            np.sin(sine, out=sine)
            sine *= self.b2b6
            sine += self.b2b3


class _NSTerms:
    """``sin(a1 t)`` and ``a2 cos(a3 t)`` at the half-step times of an input block."""

    n_terms = 2

    def __init__(self, params):
        self.a1, self.a2, self.a3 = (params[:, j].copy() for j in range(3))

    def __call__(self, t: np.ndarray, out: tuple[np.ndarray, np.ndarray]) -> None:
        s1, ds = out
        np.multiply(t[:, None], self.a1, out=s1)
        np.sin(s1, out=s1)
        np.multiply(t[:, None], self.a3, out=ds)
        np.cos(ds, out=ds)
        ds *= self.a2


class _InputBlock:
    """One buffer of per-step inputs (noise rows, time-varying terms) with its row views."""

    def __init__(self, n_terms, b, steps):
        self.noise = np.empty((steps, b))
        self.terms = tuple(np.empty((2 * steps + 1, b)) for _ in range(n_terms))
        self.noise_rows = list(self.noise)
        # rows 2r, 2r+1, 2r+2 of each term: its values at the stage times of step r
        self.term_rows = [tuple(tuple(t[2 * r : 2 * r + 3]) for t in self.terms) for r in range(steps)]


def simulate(
    plant_name,
    params,
    lambdas,
    x0,
    sigma_n,
    seed,
    n_steps=10_000,
    *,
    block=DEFAULT_BLOCK,
    input_block=DEFAULT_INPUT_BLOCK,
    prefetch=True,
    k=4.0,
):
    """B closed loops, float64; see :mod:`benchmarks.peers` for the interface.

    Noise: one ``numpy.random.default_rng(seed)`` stream, drawn input block by input block
    as ``(steps, B)``; deterministic for a given (seed, B, input_block).
    """
    params, lambdas, x0, sigma_n, g_hat = check_inputs(plant_name, params, lambdas, x0, sigma_n, n_steps)
    b = params.shape[0]
    block = max(DECIMATION, min(block, n_steps) // DECIMATION * DECIMATION)
    input_block = max(block, min(input_block, n_steps) // block * block)
    m, q1, q2, cu = eso_coefficients(lambdas, g_hat, k)
    # observer coefficients, input-major: (3 inputs [e, z1, z2], 3 outputs, B)
    coef = np.ascontiguousarray(np.stack([m, q1, q2]).transpose(0, 2, 1))
    rng = np.random.default_rng(seed)
    terms = (_M1DTerms if plant_name == "m1d" else _NSTerms)(params)

    inputs = [_InputBlock(terms.n_terms, b, input_block) for _ in range(2 if prefetch else 1)]

    def produce(j, buf):
        k0 = j * input_block
        ni = min(input_block, n_steps - k0)
        t = np.arange(2 * k0, 2 * (k0 + ni) + 1) / (2.0 * RATE)  # = k/1000, (2k+1)/2000 exactly
        terms(t, tuple(a[: 2 * ni + 1] for a in buf.terms))
        noise = buf.noise[:ni]
        _truncated_normal(rng, noise)
        noise *= sigma_n
        return buf

    # history buffers and their per-row views, built once
    XH = np.empty((block + 1, 9, b))  # [x1, x2, a1, v2, a2, v3, a3, v4, a4]
    ZH = np.empty((block + 1, 4, b))  # [e, z1, z2, z3]
    UH = np.empty((block, b))
    x_rows = [(XH[r, 0:2], *XH[r], XH[r, 1:9].reshape(4, 2 * b)) for r in range(block + 1)]
    z_rows = [(ZH[r, 1:4], ZH[r, 0:3], ZH[r, 0], ZH[r, 1]) for r in range(block + 1)]
    u_rows = list(UH)
    T3 = np.empty((3, b))
    comb = np.empty(2 * b)
    comb2 = comb.reshape(2, b)
    T2 = np.empty((2, b))
    tmp = np.empty(b)
    tmp2 = np.empty(b)
    c = np.empty(b)
    cd0, cdm, cde = np.empty(b), np.empty(b), np.empty(b)
    xs2, xs3, xs4 = np.empty(b), np.empty(b), np.empty(b)  # NS: x1 at RK4 stages 2..4
    u_last = np.empty(b)

    # B-wide constants: an array operand is cheaper per call than a Python float
    hh_b = np.full(b, 0.5 * DT)
    h_b = np.full(b, DT)
    w4 = np.array([DT / 6.0, DT / 3.0, DT / 3.0, DT / 6.0])  # RK4 weights of K1..K4
    add, sub, mul, dot, absolute, copyto, sin = (
        np.add,
        np.subtract,
        np.multiply,
        np.dot,
        np.abs,
        np.copyto,
        np.sin,
    )
    einsum = _c_einsum
    is_m1d = plant_name == "m1d"

    if is_m1d:
        b1, b2 = params[:, 0].copy(), params[:, 1].copy()
    else:
        p4, p5, p6 = params[:, 3].copy(), params[:, 4].copy(), params[:, 5].copy()
        a4u = np.empty(b)
        a5u = np.empty(b)

        def accel(xs1, xs2, s1, cd, out):
            """NS: f + g u + d* = s1 x1 + x2² + a5 u sin(a6 x2) + (a4 u + d*) -> out."""
            mul(p6, xs2, tmp)
            sin(tmp, tmp)
            mul(tmp, a5u, tmp)
            add(tmp, cd, out)
            mul(xs2, xs2, tmp2)
            add(out, tmp2, out)
            mul(s1, xs1, tmp2)
            add(out, tmp2, out)

    # initial state, ẑ_0 = [x1, x2, 0]
    XH[0, 0:2] = x0.T
    ZH[0, 1:3] = x0.T
    ZH[0, 3] = 0.0
    diverged = ~(np.abs(x0).max(axis=1) <= DIVERGENCE_BOUND)
    frozen2 = np.broadcast_to(diverged, (2, b))
    frozen3 = np.broadcast_to(diverged, (3, b))
    any_div = bool(diverged.any())

    acc = np.zeros((4, b))  # Σ|x1|, Σ|u|, Σ|Δu|, Σ|d - ẑ3|
    z_hat = np.empty((b, n_steps // DECIMATION, 3))
    n_inputs = -(-n_steps // input_block)

    pool = ThreadPoolExecutor(1) if prefetch else None
    try:
        pending = pool.submit(produce, 0, inputs[0]) if prefetch else None
        with np.errstate(all="ignore"):
            for j in range(n_inputs):
                if prefetch:
                    buf = pending.result()
                    if j + 1 < n_inputs:
                        pending = pool.submit(produce, j + 1, inputs[(j + 1) % 2])
                else:
                    buf = produce(j, inputs[0])
                noise_rows, term_rows = buf.noise_rows, buf.term_rows
                ni = min(input_block, n_steps - j * input_block)

                for i0 in range(0, ni, block):
                    nb = min(block, ni - i0)
                    for r in range(nb):
                        X, x1, x2, a1, v2, a2, v3, a3, v4, a4, K = x_rows[r]
                        Z, V, e, z1 = z_rows[r]
                        u = u_rows[r]
                        dot(cu, Z, u)  # u_k from ẑ_k
                        add(x1, noise_rows[i0 + r], e)
                        sub(e, z1, e)  # e = y_k - ẑ1_k
                        if is_m1d:
                            d0, dm, de = term_rows[i0 + r][0]  # d* at t_k, t_k + dt/2, t_k + dt
                            mul(b2, u, c)
                            add(d0, c, cd0)
                            add(dm, c, cdm)
                            add(de, c, cde)
                            # RK4 stages, acceleration b1 x2 + b2 u + d*
                            mul(b1, x2, a1)
                            add(a1, cd0, a1)
                            mul(a1, hh_b, tmp)
                            add(x2, tmp, v2)
                            mul(b1, v2, a2)
                            add(a2, cdm, a2)
                            mul(a2, hh_b, tmp)
                            add(x2, tmp, v3)
                            mul(b1, v3, a3)
                            add(a3, cdm, a3)
                            mul(a3, h_b, tmp)
                            add(x2, tmp, v4)
                            mul(b1, v4, a4)
                            add(a4, cde, a4)
                        else:
                            (s0, sm, se), (ds0, dsm, dse) = term_rows[i0 + r]
                            mul(p4, u, a4u)
                            mul(p5, u, a5u)
                            add(ds0, a4u, cd0)
                            add(dsm, a4u, cdm)
                            add(dse, a4u, cde)
                            accel(x1, x2, s0, cd0, a1)
                            mul(x2, hh_b, tmp)
                            add(x1, tmp, xs2)
                            mul(a1, hh_b, tmp)
                            add(x2, tmp, v2)
                            accel(xs2, v2, sm, cdm, a2)
                            mul(v2, hh_b, tmp)
                            add(x1, tmp, xs3)
                            mul(a2, hh_b, tmp)
                            add(x2, tmp, v3)
                            accel(xs3, v3, sm, cdm, a3)
                            mul(v3, h_b, tmp)
                            add(x1, tmp, xs4)
                            mul(a3, h_b, tmp)
                            add(x2, tmp, v4)
                            accel(xs4, v4, se, cde, a4)
                        # [x1, x2]_{k+1} = [x1, x2]_k + h/6 (K1 + 2 K2 + 2 K3 + K4)
                        dot(w4, K, comb)
                        Xn = x_rows[r + 1][0]
                        add(X, comb2, Xn)
                        # ẑ_{k+1} = ẑ_k + m e + q1 ẑ1 + q2 ẑ2
                        einsum("iob,ib->ob", coef, V, out=T3)
                        Zn = z_rows[r + 1][0]
                        add(Z, T3, Zn)
                        # divergence: freeze a loop at its last bounded state
                        if any_div:
                            copyto(Xn, X, where=frozen2)
                            copyto(Zn, Z, where=frozen3)
                        absolute(Xn, T2)
                        if not T2.max() <= DIVERGENCE_BOUND:  # also catches NaN
                            newly = ~(T2.max(axis=0) <= DIVERGENCE_BOUND)
                            diverged |= newly
                            Xn[:, newly] = X[:, newly]
                            Zn[:, newly] = Z[:, newly]
                            any_div = True
                            frozen2 = np.broadcast_to(diverged, (2, b))
                            frozen3 = np.broadcast_to(diverged, (3, b))

                    # per-history-block reductions: criteria and the 100 Hz record
                    k0 = j * input_block + i0
                    uh = UH[:nb]
                    acc[0] += np.abs(XH[:nb, 0]).sum(axis=0)
                    acc[1] += np.abs(uh).sum(axis=0)
                    acc[2] += np.abs(np.diff(uh, axis=0)).sum(axis=0)
                    if k0:
                        acc[2] += np.abs(uh[0] - u_last)
                    dev = XH[:nb, 2] - g_hat * uh - ZH[:nb, 3]  # d_k - ẑ3_k, d_k = a1 - ĝ u_k
                    acc[3] += np.abs(dev).sum(axis=0)
                    s = k0 // DECIMATION
                    z_hat[:, s : s + nb // DECIMATION, :] = ZH[:nb:DECIMATION, 1:4].transpose(2, 0, 1)
                    u_last[:] = uh[nb - 1]
                    XH[0, 0:2] = XH[nb, 0:2]
                    ZH[0, 1:4] = ZH[nb, 1:4]
    finally:
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)

    criteria = acc.T.copy()
    criteria[:, [0, 1, 3]] *= DT
    criteria[diverged] = np.inf
    return criteria, z_hat, diverged
