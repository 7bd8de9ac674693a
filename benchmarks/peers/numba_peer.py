"""Numba peer: one compiled kernel per plant, ``prange`` over the loops (all cores).

Each loop's whole horizon runs inside one iteration of the parallel loop, in registers:
docs/method.md §1.4–§1.7 exactly (classical RK4 with u held and time-varying terms at t_k, t_k + dt/2,
t_k + dt; exact ZOH observer in esojax's increment form; rectangle-rule criteria; 100 Hz ẑ
record; divergence freezes the loop and gives +inf criteria), float64,
``@njit(parallel=True, fastmath=False)``.

What is done to make it fast:

- Everything per loop is hoisted out of the step loop: the 9 observer coefficients (exact ZOH
  with the controller substituted, computed on the host in float64), the controller row,
  products of plant parameters (M1D: b2 b3, b2 b4, b2 b6, 2π b7). The step loop touches memory
  only to read the shared half-step time table (``t_j = j / 2000``, exact as ``k / 1000``;
  160 KB, stays in L2) and to write ẑ every 10th step straight into the output.
- The time-varying terms at ``t_k + dt`` are carried to the next step as its ``t_k`` values, so
  each step evaluates them at two times, not three (M1D: d*; NS: sin(a1 t) and a2 cos(a3 t)).
- ``g u`` (M1D) or ``a4 u``, ``a5 u`` (NS) once per step, not per stage; ``d_k = a1 - ĝ u_k``
  from the first RK4 stage, no extra plant evaluation.
- The 10-step decimation is a nested loop (no modulo); no allocation or temporary arrays.
- Noise: ``np.random.standard_normal()`` per step, rejected to [-3, 3] (a truncated normal);
  each loop seeds its thread's generator with ``np.random.seed`` from a 32-bit mix of
  (seed, loop index), so results do not depend on the threading. Loops with σn = 0 draw nothing.
  This generator (MT19937 + Marsaglia's polar method, ~30-40 ns a draw) is more than half of a
  noisy M1D step; without noise the same kernel runs about 2.3x faster.
- Terms off the state's dependency chain are grouped first (``b1 v + (b2 u + d*)``): with
  ``fastmath=False`` LLVM may not reassociate, and that chain is what bounds one loop's speed.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from benchmarks.peers import (
    DECIMATION,
    DIVERGENCE_BOUND,
    DT,
    NOISE_BOUND,
    RATE,
    check_inputs,
    eso_coefficients,
)

_H = DT
_HH = 0.5 * DT
_H6 = DT / 6.0


def loop_seeds(seed: int, n: int) -> np.ndarray:
    """32-bit seed of loop i: splitmix64 of ``(seed << 32) + i``, low 32 bits."""
    with np.errstate(over="ignore"):
        x = (np.uint64(seed & 0xFFFFFFFF) << np.uint64(32)) + np.arange(n, dtype=np.uint64)
        x = x + np.uint64(0x9E3779B97F4A7C15)
        x = (x ^ (x >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        x = (x ^ (x >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
        x = x ^ (x >> np.uint64(31))
    return (x & np.uint64(0xFFFFFFFF)).astype(np.uint32)


@njit(inline="always")
def _truncated_normal():
    while True:
        xi = np.random.standard_normal()
        if -NOISE_BOUND <= xi <= NOISE_BOUND:
            return xi


@njit(inline="always")
def _m1d_dstar(t, b2b3, b2b4, b5, b2b6, w):
    """M1D d*(t); saw(2π b5 (t-5)) is b5 (t-5) periods of the rising sawtooth."""
    if t < 2.5:
        return 0.0
    if t < 5.0:
        return b2b3
    if t < 7.5:
        cycles = b5 * (t - 5.0)
        return b2b3 + b2b4 * (2.0 * (cycles - np.floor(cycles)) - 1.0)
    return b2b3 + b2b6 * np.sin(w * (t - 7.5))


@njit(inline="always")
def _freeze(i, s, z1, z2, z3, n_samples, zhat, crit, div):
    """Loop i diverged during sample s: ẑ stays at its last value, criteria +inf."""
    for s2 in range(s + 1, n_samples):
        zhat[i, s2, 0] = z1
        zhat[i, s2, 1] = z2
        zhat[i, s2, 2] = z3
    for c in range(4):
        crit[i, c] = np.inf
    div[i] = True


@njit(parallel=True, fastmath=False, cache=False)
def _run_m1d(params, coef, cu, x0, sigma, seeds, tgrid, n_samples, g_hat, crit, zhat, div):
    n_loops = params.shape[0]
    cu1, cu2, cu3 = cu[0], cu[1], cu[2]
    for i in prange(n_loops):
        b1 = params[i, 0]
        b2 = params[i, 1]
        b2b3 = b2 * params[i, 2]
        b2b4 = b2 * params[i, 3]
        b5 = params[i, 4]
        b2b6 = b2 * params[i, 5]
        w = 2.0 * np.pi * params[i, 6]
        m1, m2, m3 = coef[i, 0], coef[i, 1], coef[i, 2]
        p11, p21, p31 = coef[i, 3], coef[i, 4], coef[i, 5]
        p12, p22, p32 = coef[i, 6], coef[i, 7], coef[i, 8]
        sig = sigma[i]
        noisy = sig > 0.0
        if noisy:
            np.random.seed(seeds[i])
        x1 = x0[i, 0]
        x2 = x0[i, 1]
        z1 = x1
        z2 = x2
        z3 = 0.0
        u_prev = cu1 * z1 + cu2 * z2 + cu3 * z3
        iae = 0.0
        iac = 0.0
        iacd = 0.0
        iadee = 0.0
        if not (abs(x1) <= DIVERGENCE_BOUND and abs(x2) <= DIVERGENCE_BOUND):
            _freeze(i, -1, z1, z2, z3, n_samples, zhat, crit, div)
            continue
        d0 = _m1d_dstar(tgrid[0], b2b3, b2b4, b5, b2b6, w)
        k = 0
        alive = True
        for s in range(n_samples):
            zhat[i, s, 0] = z1
            zhat[i, s, 1] = z2
            zhat[i, s, 2] = z3
            for _ in range(DECIMATION):
                y = x1
                if noisy:
                    y += sig * _truncated_normal()
                u = cu1 * z1 + cu2 * z2 + cu3 * z3
                dm = _m1d_dstar(tgrid[2 * k + 1], b2b3, b2b4, b5, b2b6, w)
                de = _m1d_dstar(tgrid[2 * k + 2], b2b3, b2b4, b5, b2b6, w)
                # RK4, u held; acceleration f + g u + d* = b1 x2 + (b2 u + d*): the bracket
                # is off the x2 dependency chain, which is what bounds a loop's speed
                gu = b2 * u
                gud0 = gu + d0
                gudm = gu + dm
                gude = gu + de
                a1 = b1 * x2 + gud0
                v2 = x2 + _HH * a1
                a2 = b1 * v2 + gudm
                v3 = x2 + _HH * a2
                a3 = b1 * v3 + gudm
                v4 = x2 + _H * a3
                a4 = b1 * v4 + gude
                x1n = x1 + _H6 * (x2 + 2.0 * v2 + 2.0 * v3 + v4)
                x2n = x2 + _H6 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
                # criteria at sample k (d_k = f + (g - ĝ) u + d* = a1 - ĝ u)
                iae += abs(x1)
                iac += abs(u)
                iacd += abs(u - u_prev)
                iadee += abs(a1 - g_hat * u - z3)
                if not (abs(x1n) <= DIVERGENCE_BOUND and abs(x2n) <= DIVERGENCE_BOUND):
                    alive = False
                    break
                # observer: ẑ += m e + p1 ẑ1 + p2 ẑ2
                e = y - z1
                dz1 = m1 * e + p11 * z1 + p12 * z2
                dz2 = m2 * e + p21 * z1 + p22 * z2
                dz3 = m3 * e + p31 * z1 + p32 * z2
                z1 += dz1
                z2 += dz2
                z3 += dz3
                x1 = x1n
                x2 = x2n
                u_prev = u
                d0 = de
                k += 1
            if not alive:
                _freeze(i, s, z1, z2, z3, n_samples, zhat, crit, div)
                break
        if alive:
            crit[i, 0] = iae * DT
            crit[i, 1] = iac * DT
            crit[i, 2] = iacd
            crit[i, 3] = iadee * DT
            div[i] = False


@njit(parallel=True, fastmath=False, cache=False)
def _run_ns(params, coef, cu, x0, sigma, seeds, tgrid, n_samples, g_hat, crit, zhat, div):
    n_loops = params.shape[0]
    cu1, cu2, cu3 = cu[0], cu[1], cu[2]
    for i in prange(n_loops):
        a1p = params[i, 0]
        a2p = params[i, 1]
        a3p = params[i, 2]
        a4p = params[i, 3]
        a5p = params[i, 4]
        a6p = params[i, 5]
        m1, m2, m3 = coef[i, 0], coef[i, 1], coef[i, 2]
        p11, p21, p31 = coef[i, 3], coef[i, 4], coef[i, 5]
        p12, p22, p32 = coef[i, 6], coef[i, 7], coef[i, 8]
        sig = sigma[i]
        noisy = sig > 0.0
        if noisy:
            np.random.seed(seeds[i])
        x1 = x0[i, 0]
        x2 = x0[i, 1]
        z1 = x1
        z2 = x2
        z3 = 0.0
        u_prev = cu1 * z1 + cu2 * z2 + cu3 * z3
        iae = 0.0
        iac = 0.0
        iacd = 0.0
        iadee = 0.0
        if not (abs(x1) <= DIVERGENCE_BOUND and abs(x2) <= DIVERGENCE_BOUND):
            _freeze(i, -1, z1, z2, z3, n_samples, zhat, crit, div)
            continue
        t0 = tgrid[0]
        s0 = np.sin(a1p * t0)  # sin(a1 t) at t_k, carried from the previous step's t_k + dt
        ds0 = a2p * np.cos(a3p * t0)  # d*(t_k)
        k = 0
        alive = True
        for s in range(n_samples):
            zhat[i, s, 0] = z1
            zhat[i, s, 1] = z2
            zhat[i, s, 2] = z3
            for _ in range(DECIMATION):
                y = x1
                if noisy:
                    y += sig * _truncated_normal()
                u = cu1 * z1 + cu2 * z2 + cu3 * z3
                tm = tgrid[2 * k + 1]
                te = tgrid[2 * k + 2]
                sm = np.sin(a1p * tm)
                se = np.sin(a1p * te)
                dsm = a2p * np.cos(a3p * tm)
                dse = a2p * np.cos(a3p * te)
                a4u = a4p * u
                a5u = a5p * u
                # RK4, u held; acceleration f + g u + d* = sin(a1 t) x1 + x2² + g u + d*
                # (a4 u + d*) at the three stage times, off the state dependency chain
                c0 = a4u + ds0
                cm = a4u + dsm
                ce = a4u + dse
                k1x = x2
                k1v = (s0 * x1 + x2 * x2) + (a5u * np.sin(a6p * x2) + c0)
                xs = x1 + _HH * k1x
                vs = x2 + _HH * k1v
                k2x = vs
                k2v = (sm * xs + vs * vs) + (a5u * np.sin(a6p * vs) + cm)
                xs = x1 + _HH * k2x
                vs = x2 + _HH * k2v
                k3x = vs
                k3v = (sm * xs + vs * vs) + (a5u * np.sin(a6p * vs) + cm)
                xs = x1 + _H * k3x
                vs = x2 + _H * k3v
                k4x = vs
                k4v = (se * xs + vs * vs) + (a5u * np.sin(a6p * vs) + ce)
                x1n = x1 + _H6 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x)
                x2n = x2 + _H6 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v)
                iae += abs(x1)
                iac += abs(u)
                iacd += abs(u - u_prev)
                iadee += abs(k1v - g_hat * u - z3)
                if not (abs(x1n) <= DIVERGENCE_BOUND and abs(x2n) <= DIVERGENCE_BOUND):
                    alive = False
                    break
                e = y - z1
                dz1 = m1 * e + p11 * z1 + p12 * z2
                dz2 = m2 * e + p21 * z1 + p22 * z2
                dz3 = m3 * e + p31 * z1 + p32 * z2
                z1 += dz1
                z2 += dz2
                z3 += dz3
                x1 = x1n
                x2 = x2n
                u_prev = u
                s0 = se
                ds0 = dse
                k += 1
            if not alive:
                _freeze(i, s, z1, z2, z3, n_samples, zhat, crit, div)
                break
        if alive:
            crit[i, 0] = iae * DT
            crit[i, 1] = iac * DT
            crit[i, 2] = iacd
            crit[i, 3] = iadee * DT
            div[i] = False


_KERNELS = {"m1d": _run_m1d, "ns": _run_ns}


def simulate(plant_name, params, lambdas, x0, sigma_n, seed, n_steps=10_000, *, k=4.0):
    """B closed loops, float64; see :mod:`benchmarks.peers` for the interface.

    Loop i draws its noise from a generator seeded by (seed, i) only (:func:`loop_seeds`).
    """
    params, lambdas, x0, sigma_n, g_hat = check_inputs(plant_name, params, lambdas, x0, sigma_n, n_steps)
    b = params.shape[0]
    m, q1, q2, cu = eso_coefficients(lambdas, g_hat, k)
    coef = np.ascontiguousarray(np.concatenate([m, q1, q2], axis=1))  # (B, 9)
    tgrid = np.arange(2 * n_steps + 1) / (2.0 * RATE)  # half-step times, t_j = j / 2000
    n_samples = n_steps // DECIMATION
    crit = np.empty((b, 4))
    z_hat = np.empty((b, n_samples, 3))
    diverged = np.empty(b, dtype=np.bool_)
    _KERNELS[plant_name](
        params,
        coef,
        cu,
        x0,
        sigma_n,
        loop_seeds(seed, b),
        tgrid,
        n_samples,
        float(g_hat),
        crit,
        z_hat,
        diverged,
    )
    return crit, z_hat, diverged


def warmup() -> None:
    """Compile both kernels (on a tiny batch) so that timings exclude compilation."""
    for plant_name, n_params in (("ns", 6), ("m1d", 7)):
        params = np.full((2, n_params), 0.5)
        simulate(
            plant_name,
            params,
            np.full((2, 3), -10.0),
            np.zeros((2, 2)),
            sigma_n=np.array([0.0, 0.01]),
            seed=0,
            n_steps=DECIMATION,
        )
