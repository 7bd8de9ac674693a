"""Peer implementations of the esojax closed loop (docs/method.md §1.4–§1.7) for the throughput benchmark.

Each peer module (:mod:`benchmarks.peers.numpy_peer`, :mod:`benchmarks.peers.numba_peer`)
exposes ``simulate(plant_name, params (B, P), lambdas (B, 3), x0 (B, 2), sigma_n (B,), seed,
n_steps=10000) -> (criteria (B, 4) [IAE, IAC, IACD, IADEE], z_hat (B, n_steps // 10, 3),
diverged (B,))``, all float64. This package holds what they share (plant constants, the exact
ZOH coefficients of the observer, computed once per loop on the host in float64) and
:func:`check_against_esojax`, the agreement check the benchmark runs before timing a peer.

Nothing here imports jax or esojax at module level, so a peer can be timed in a process that
never loads them.
"""

from __future__ import annotations

import numpy as np

DT = 1e-3
RATE = 1000  # times are formed as k / RATE (and (2k+1) / (2 RATE)) so 2.5 s etc. are exact
DECIMATION = 10
NOISE_BOUND = 3.0
DIVERGENCE_BOUND = 1e3
K_DEFAULT = 4.0

#: plant name -> (number of parameters, g_hat)  (docs/method.md §2; NS uses g_hat = +1, not the paper's -1)
PLANTS = {"ns": (6, 1.0), "m1d": (7, -20.0)}


def check_inputs(plant_name, params, lambdas, x0, sigma_n, n_steps):
    """Common argument handling of the peers: float64 C-contiguous arrays of the right shapes."""
    if plant_name not in PLANTS:
        raise ValueError(f"unknown plant {plant_name!r}; known: {sorted(PLANTS)}")
    n_params, g_hat = PLANTS[plant_name]
    params = np.ascontiguousarray(params, dtype=np.float64)
    lambdas = np.ascontiguousarray(lambdas, dtype=np.float64)
    x0 = np.ascontiguousarray(x0, dtype=np.float64)
    b = params.shape[0]
    sigma_n = np.ascontiguousarray(np.broadcast_to(np.asarray(sigma_n, np.float64), (b,)))
    if params.shape != (b, n_params):
        raise ValueError(f"params must be (B, {n_params}), got {params.shape}")
    if lambdas.shape != (b, 3):
        raise ValueError(f"lambdas must be (B, 3), got {lambdas.shape}")
    if x0.shape != (b, 2):
        raise ValueError(f"x0 must be (B, 2), got {x0.shape}")
    if np.any(lambdas >= 0):
        raise ValueError("lambdas must all be < 0 (Hurwitz observer)")
    if n_steps <= 0 or n_steps % DECIMATION:
        raise ValueError(f"n_steps must be a positive multiple of {DECIMATION}, got {n_steps}")
    return params, lambdas, x0, sigma_n, g_hat


def observer_gains(lambdas: np.ndarray) -> np.ndarray:
    """``l (B, 3)`` placing the eigenvalues of ``H = A3 - l c3ᵀ`` at ``lambdas (B, 3)``."""
    l1, l2, l3 = lambdas[:, 0], lambdas[:, 1], lambdas[:, 2]
    return np.stack([-(l1 + l2 + l3), l1 * l2 + l1 * l3 + l2 * l3, -(l1 * l2 * l3)], axis=-1)


def zoh_integral(lambdas: np.ndarray, dt: float = DT) -> np.ndarray:
    """``Ψ = ∫₀^dt exp(H s) ds`` per loop, ``(B, 3, 3)`` float64, vectorised over the loops.

    As in esojax, ``H`` is balanced by ``T = diag(1, 1/ω, 1/ω²)`` (ω a power of two near
    ``l3^(1/3)``, exact to apply and undo). Then, with ``X = H̃ τ``, ``τ = dt 2^-s`` (``s`` per
    loop so that ``‖X‖∞ ≤ 1/2``): ``Q = Σ_n Xⁿ/(n+1)!`` (degree 20: truncation < 1e-26),
    ``E = exp(X) = I + X Q``, ``∫₀^τ = τ Q``, and ``s`` doublings ``∫₀^{2τ} = (I + E(τ)) ∫₀^τ``,
    ``E(2τ) = E(τ)²``. Struct-of-arrays ``(3, 3, B)`` einsums: milliseconds for 16 384 loops
    (scipy's batched ``expm`` loops over the matrices in Python); it agrees with
    ``scipy.linalg.expm`` of the augmented matrix to ~1e-15.
    """
    gains = observer_gains(lambdas)
    b = lambdas.shape[0]
    omega = np.exp2(np.round(np.log2(gains[:, 2]) / 3.0))
    scale = np.stack([np.ones(b), 1.0 / omega, 1.0 / omega**2])  # (3, B)
    h = np.zeros((3, 3, b))
    h[:, 0] = -gains.T
    h[0, 1] = 1.0
    h[1, 2] = 1.0
    h_bal = h * scale[:, None, :] / scale[None, :, :]
    norm = np.abs(h_bal).sum(axis=1).max(axis=0) * dt
    s = np.maximum(0, np.ceil(np.log2(np.maximum(norm, 1e-300) / 0.5))).astype(np.int64)
    x = h_bal * (dt * np.exp2(-s))
    eye = np.eye(3)[:, :, None]
    mm = "ijb,jkb->ikb"
    term = np.broadcast_to(eye, (3, 3, b))
    q = term.copy()
    for n in range(1, 21):
        term = np.einsum(mm, term, x) / (n + 1)
        q += term
    e = eye + np.einsum(mm, x, q)
    for step in range(int(s.max(initial=0))):
        doubling = step < s
        q = np.where(doubling, 0.5 * np.einsum(mm, eye + e, q), q)
        e = np.where(doubling, np.einsum(mm, e, e), e)
    psi_bal = q * dt  # (3, 3, B)
    psi = psi_bal * scale[None, :, :] / scale[:, None, :]
    return np.ascontiguousarray(psi.transpose(2, 0, 1))


def eso_coefficients(lambdas: np.ndarray, g_hat: float, k: float = K_DEFAULT):
    """Per-loop coefficients of the closed-loop observer increment, ``(m, q1, q2)`` each ``(B, 3)``.

    esojax's increment form is ``Δz = Ψ (A3 z + b u + l (y - z1))`` with ``b = [0, g_hat, 0]``.
    With the controller ``u = (-k1 z1 - k2 z2 - z3) / g_hat`` substituted, ``A3 z + b u =
    [z2, -k1 z1 - k2 z2, 0]`` (``z3`` cancels exactly), so

        Δz = m e + q1 z1 + q2 z2,   e = y - z1,
        m = Ψ l,  q1 = -k1 Ψ[:, 1],  q2 = Ψ[:, 0] - k2 Ψ[:, 1],

    the same map with 9 multiplies per step instead of 12 and no division by ``g_hat``.
    Returns also the controller row ``cu (3,)`` with ``u = cu · z``.
    """
    k1, k2 = k * k, 2.0 * k
    psi = zoh_integral(lambdas)
    gains = observer_gains(lambdas)
    m = np.einsum("bij,bj->bi", psi, gains)
    q1 = -k1 * psi[:, :, 1]
    q2 = psi[:, :, 0] - k2 * psi[:, :, 1]
    cu = np.array([-k1, -k2, -1.0]) / g_hat
    return m, q1, q2, cu


def sample_inputs(plant_name: str, n: int, seed: int = 0, noisy: bool = False):
    """``n`` loops drawn uniformly from the sampling ranges (docs/method.md §2.3), λ from [-80, -1].

    σn = 0 unless noisy.

    Returns ``params (n, P), lambdas (n, 3), x0 (n, 2), sigma_n (n,)``, float64.
    """
    ranges = {
        "ns": ([0, 0, 0, 0.5, 0, 0], [2, 1, 2, 1.5, 0.3, 2], 1.0, 0.01),
        "m1d": ([-20, -30, 0, 0, 0, 0, 0], [-4, -10, 0.5, 0.5, 2, 0.5, 2], np.pi, 0.02),
    }
    lo, hi, xr, sr = ranges[plant_name]
    rng = np.random.default_rng([seed, n, len(plant_name)])
    params = rng.uniform(lo, hi, size=(n, len(lo)))
    lambdas = rng.uniform(-80.0, -1.0, size=(n, 3))
    x0 = rng.uniform(-xr, xr, size=(n, 2))
    sigma_n = rng.uniform(0.0, sr, size=n) if noisy else np.zeros(n)
    return params, lambdas, x0, sigma_n


def check_against_esojax(module, n: int = 64, seed: int = 0, strict: bool = True) -> dict:
    """Compare a peer with ``esojax.simulate`` on ``n`` noise-free loops of each plant.

    Parameters are drawn uniformly from the sampling ranges (docs/method.md §2.3), λ from [-80, -1], σn = 0.
    Criteria must agree within 0.5 % relative; ``z_hat`` within 0.5 % of each loop's channel max |·|;
    divergence flags must match.

    Returns ``{plant: {"criteria_rel": worst relative error per criterion (4,),
    "z_hat_rel": worst error / channel max per channel (3,), "diverged": count, "ok": bool}}``
    and ``"ok"`` for all; with ``strict`` raises ``AssertionError`` when a plant fails.
    """
    import esojax

    tol = 5e-3
    report = {}
    for plant in ("ns", "m1d"):
        params, lambdas, x0, sigma_n = sample_inputs(plant, n, seed)
        crit, zh, div = module.simulate(plant, params, lambdas, x0, sigma_n=sigma_n, seed=seed)
        ref = esojax.simulate(plant, params, lambdas, x0, sigma_n=sigma_n, seed=seed)
        rcrit = np.asarray(ref.criteria_array, np.float64)
        rzh = np.asarray(ref.z_hat, np.float64)
        rdiv = np.asarray(ref.diverged)
        same_div = bool(np.array_equal(div, rdiv))
        live = ~(div | rdiv)
        crit_rel = np.max(
            np.abs(crit[live] - rcrit[live]) / np.maximum(np.abs(rcrit[live]), 1e-300),
            axis=0,
            initial=0.0,
        )
        zscale = np.max(np.abs(rzh[live]), axis=1)  # (n_live, 3)
        zerr = np.max(np.abs(zh[live] - rzh[live]), axis=1)
        z_rel = np.max(zerr / np.maximum(zscale, 1e-300), axis=0, initial=0.0)
        ok = same_div and bool(np.all(crit_rel <= tol)) and bool(np.all(z_rel <= tol))
        report[plant] = {
            "criteria_rel": crit_rel,
            "z_hat_rel": z_rel,
            "diverged": int(div.sum()),
            "diverged_match": same_div,
            "ok": ok,
        }
    report["ok"] = all(report[p]["ok"] for p in ("ns", "m1d"))
    if strict and not report["ok"]:
        name = getattr(module, "__name__", module)
        raise AssertionError(f"{name} disagrees with esojax: {report}")
    return report
