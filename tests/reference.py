"""Independent float64 NumPy reference of the closed loop (docs/method.md §1 and §2).

This module is a test oracle: it is written from docs/method.md alone, on purpose without
importing anything from ``esojax``, so that agreement between the two is evidence that both read
docs/method.md the same way. It favours literal transcription of its §1.4–§1.7 over speed.

Choices docs/method.md leaves open, made here and written down so a mismatch can be diagnosed:

- Divergence is checked on the initial state x(t_0) and on every new state x(t_{k+1}) produced
  by the RK4 step, k = 0..N-1 (so x(t_N) counts too). A non-finite observer state or control
  also counts as divergence (it can only arise from a blown-up loop and would otherwise leak NaN).
  Once diverged, a loop keeps its last good (x, z_hat) for the rest of the horizon, so every
  recorded value stays finite; its criteria are reported as +inf.
- M1D's d*(t): the last piece (t >= 7.5) is also used at t = 10, which the RK4 step of the last
  sample evaluates; the first piece is used for t < 2.5 (including negative t, never reached).
  The sawtooth phase is computed as b5 (t - 5) directly, i.e. saw(2*pi*b5*(t-5)) with the 2*pi
  cancelled analytically, which keeps exact phases exact.
- Sample and RK4 stage times are formed as k / r, (2k+1) / (2r), (k+1) / r with r = 1/dt when
  1/dt is an integer (r = 1000 by default), so boundary times such as 2.5 s are exact floats.
- Actuator limits (docs/method.md §1.9), literally: the applied u_a,k = clip(clip(u_k, low, high),
  u_a,k-1 - du_max dt, u_a,k-1 + du_max dt) from u_a,-1 = clip(0, low, high); plant, observer,
  the total disturbance d_k and IAC/IACD all take u_a,k. ``observer_input="commanded"`` feeds the
  observer u_k instead (not docs/method.md's loop: a test's counterfactual, to show it matters).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm

__all__ = [
    "observer_gains_ref",
    "discretise_ref",
    "RefPlant",
    "NS_REF",
    "M1D_REF",
    "simulate_ref",
    "RefPlant1",
    "simulate_ref_order1",
    "truncnorm_std_factor",
    "DIVERGENCE_BOUND",
]

DIVERGENCE_BOUND = 1e3

Array = np.ndarray
Params = Mapping[str, Array]


# ----------------------------------------------------------------------------- observer


def observer_gains_ref(lambdas) -> Array:
    """ESO gains from the eigenvalues of H (pole placement, docs/method.md §1.2).

    Args:
        lambdas: array (..., 3) of eigenvalues λ1, λ2, λ3.

    Returns:
        float64 array (..., 3): [l1, l2, l3] with l1 = -(λ1+λ2+λ3), l2 = λ1λ2+λ1λ3+λ2λ3,
        l3 = -λ1λ2λ3, i.e. the coefficients of the characteristic polynomial
        s³ + l1 s² + l2 s + l3 = (s-λ1)(s-λ2)(s-λ3).
    """
    lam = np.asarray(lambdas, dtype=np.float64)
    if lam.shape[-1:] != (3,):
        raise ValueError(f"lambdas must have shape (..., 3), got {lam.shape}")
    l1_, l2_, l3_ = lam[..., 0], lam[..., 1], lam[..., 2]
    return np.stack([-(l1_ + l2_ + l3_), l1_ * l2_ + l1_ * l3_ + l2_ * l3_, -(l1_ * l2_ * l3_)], axis=-1)


def _eso_matrices(lambdas, g_hat: float) -> tuple[Array, Array, Array]:
    """Continuous ESO: H (3,3), b (3,), l (3,) for one loop."""
    l = observer_gains_ref(lambdas)
    a3 = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]])
    h = a3.copy()
    h[:, 0] -= l  # H = A3 - l c3^T with c3 = e1: only the first column changes
    b = np.array([0.0, float(g_hat), 0.0])
    return h, b, l


def discretise_ref(lambdas, g_hat: float, dt: float = 1e-3) -> tuple[Array, Array, Array]:
    """Exact zero-order-hold discretisation of the ESO for one loop (docs/method.md §1.4).

    The augmented matrix M = [[H, b, l], [0, 0, 0]] (5x5) treats u and y as constant states over
    the step, so expm(M dt) holds Φ = e^{H dt} and the two input integrals ∫ e^{H s} ds · (b, l)
    in one exact evaluation.

    Args:
        lambdas: array (3,) of eigenvalues of H.
        g_hat: the nominal input gain ĝ.
        dt: sample period.

    Returns:
        (Phi (3,3), Gamma_u (3,), Gamma_y (3,)) such that
        z_hat_{k+1} = Phi z_hat_k + Gamma_u u_k + Gamma_y y_k.
    """
    lam = np.asarray(lambdas, dtype=np.float64).reshape(3)
    h, b, l = _eso_matrices(lam, g_hat)
    m = np.zeros((5, 5))
    m[:3, :3] = h
    m[:3, 3] = b
    m[:3, 4] = l
    e = expm(m * dt)
    return e[:3, :3].copy(), e[:3, 3].copy(), e[:3, 4].copy()


# ----------------------------------------------------------------------------- plants


@dataclass(frozen=True)
class RefPlant:
    """A benchmark plant x1' = x2, x2' = f + g u + d*  (docs/method.md §1.1, §2).

    Attributes:
        name: short name ("ns", "m1d").
        param_names: parameter names in the order of docs/method.md §2.
        g_hat: nominal input gain ĝ used by the ESO and controller.
        f: f(p, x1, x2, t) -> (B,), p a dict name -> (B,), x1, x2 (B,), t a float.
        g: g(p, x1, x2, t) -> (B,).
        d_star: d_star(p, t) -> (B,).
    """

    name: str
    param_names: tuple[str, ...]
    g_hat: float
    f: Callable[[Params, Array, Array, float], Array]
    g: Callable[[Params, Array, Array, float], Array]
    d_star: Callable[[Params, float], Array]


def _ns_f(p, x1, x2, t):
    return np.sin(p["a1"] * t) * x1 + x2**2


def _ns_g(p, x1, x2, t):
    return p["a4"] + p["a5"] * np.sin(p["a6"] * x2)


def _ns_d(p, t):
    return p["a2"] * np.cos(p["a3"] * t)


# docs/method.md §2.1: ĝ = +1, not the paper's -1 (which violates Assumption 5 and diverges).
NS_REF = RefPlant(
    name="ns",
    param_names=("a1", "a2", "a3", "a4", "a5", "a6"),
    g_hat=1.0,
    f=_ns_f,
    g=_ns_g,
    d_star=_ns_d,
)


def _saw_from_phase(phase):
    """Rising sawtooth saw(2π·phase): period 1 in phase, range [-1, 1), -1 at integer phase."""
    return 2.0 * (phase - np.floor(phase)) - 1.0


def _m1d_f(p, x1, x2, t):
    return p["b1"] * x2


def _m1d_g(p, x1, x2, t):
    return p["b2"] * np.ones_like(x2)


def _m1d_d(p, t):
    b2 = p["b2"]
    if t < 2.5:
        return np.zeros_like(b2)
    if t < 5.0:
        return b2 * p["b3"]
    if t < 7.5:
        return b2 * (p["b3"] + p["b4"] * _saw_from_phase(p["b5"] * (t - 5.0)))
    # t >= 7.5, including the RK4 end-stage time t = 10 of the last sample
    return b2 * (p["b3"] + p["b6"] * np.sin(2.0 * np.pi * p["b7"] * (t - 7.5)))


M1D_REF = RefPlant(
    name="m1d",
    param_names=("b1", "b2", "b3", "b4", "b5", "b6", "b7"),
    g_hat=-20.0,
    f=_m1d_f,
    g=_m1d_g,
    d_star=_m1d_d,
)


# ----------------------------------------------------------------------------- simulation


def _time_fns(dt: float):
    """Return (t_k, t_{k+1/2}, t_{k+1}) as functions of the integer k.

    Dividing an integer by an integer rate keeps times such as 2.5 s exact, where k*dt with
    dt = 1e-3 (not representable) could land one ulp off a piecewise boundary.
    """
    rate = 1.0 / dt
    r = round(rate)
    if r > 0 and abs(rate - r) <= 1e-9 * r:
        rf = float(r)
        return (lambda k: k / rf), (lambda k: (2 * k + 1) / (2.0 * rf)), (lambda k: (k + 1) / rf)
    return (lambda k: k * dt), (lambda k: (k + 0.5) * dt), (lambda k: (k + 1) * dt)


def _actuator_ref(u_limits, du_max, dt):
    """``(start, apply)``: u_a,-1 for B loops and ``apply(u_k, u_a,k-1) -> u_a,k`` (docs/method.md
    §1.9); with neither limit, ``apply`` returns u_k itself."""

    def apply(u, before):
        if u_limits is not None:
            u = np.minimum(np.maximum(u, float(u_limits[0])), float(u_limits[1]))
        if du_max is not None:
            u = np.minimum(np.maximum(u, before - du_max * dt), before + du_max * dt)
        return u

    def start(bsz):
        rest = np.zeros(bsz)
        if u_limits is not None:
            rest = np.minimum(np.maximum(rest, float(u_limits[0])), float(u_limits[1]))
        return rest

    return start, apply


def simulate_ref(
    plant: RefPlant,
    params: Mapping[str, object],
    lambdas,
    x0,
    noise=None,
    k: float = 4.0,
    n_steps: int = 10000,
    dt: float = 1e-3,
    decimation: int = 10,
    u_limits=None,
    du_max=None,
    observer_input: str = "applied",
) -> dict:
    """Closed-loop simulation of B independent loops, literally as docs/method.md §1.4–§1.9 (and §6.1).

    Args:
        plant: a RefPlant (NS_REF, M1D_REF or user-defined).
        params: dict name -> scalar or array (B,), for every name in plant.param_names.
        lambdas: (B, 3) ESO eigenvalues per loop (or (3,), broadcast).
        x0: (B, 2) initial plant state per loop (or (2,), broadcast).
        noise: (B, n_steps) already-scaled measurement noise n_k (σn·ξ_k); None means zeros.
        k: controller gain, k1 = k², k2 = 2k.
        n_steps: N, number of samples.
        dt: sample period.
        decimation: steps per recorded z_hat sample (10: 100 Hz at dt = 1 ms).
        u_limits: (low, high) of the applied input, or None (docs/method.md §1.9).
        du_max: the applied input's rate limit per second, or None.
        observer_input: "applied" (docs/method.md) or "commanded" (the observer fed u_k).

    Returns:
        dict with
          "criteria": dict "IAE", "IAC", "IACD", "IADEE" -> (B,) float64 (+inf when diverged),
          "z_hat": (B, n_steps // decimation, 3), z_hat_k for k = 0, m, 2m, ... (m = decimation),
          "diverged": (B,) bool,
          "x1": (B, n_steps), x1(t_k),
          "u": (B, n_steps), the applied u_a,k (u_k without limits),
          "u_commanded": (B, n_steps), u_k.
        Nothing returned is NaN; a diverged loop's trajectories stay at its last good state.
    """
    lam = np.atleast_2d(np.asarray(lambdas, dtype=np.float64))
    x0a = np.atleast_2d(np.asarray(x0, dtype=np.float64))
    if lam.shape[-1] != 3 or lam.ndim != 2:
        raise ValueError(f"lambdas must have shape (B, 3), got {lam.shape}")
    if x0a.shape[-1] != 2 or x0a.ndim != 2:
        raise ValueError(f"x0 must have shape (B, 2), got {x0a.shape}")
    p_arrays = {n: np.atleast_1d(np.asarray(params[n], dtype=np.float64)) for n in plant.param_names}
    bsz = max([lam.shape[0], x0a.shape[0]] + [v.shape[0] for v in p_arrays.values()])
    lam = np.broadcast_to(lam, (bsz, 3))
    x0a = np.broadcast_to(x0a, (bsz, 2))
    p = {n: np.broadcast_to(v, (bsz,)).copy() for n, v in p_arrays.items()}
    if noise is None:
        noise_a = np.zeros((bsz, n_steps))
    else:
        noise_a = np.broadcast_to(np.asarray(noise, dtype=np.float64), (bsz, n_steps))

    g_hat = float(plant.g_hat)
    k1, k2 = k * k, 2.0 * k

    phi = np.empty((bsz, 3, 3))
    gam_u = np.empty((bsz, 3))
    gam_y = np.empty((bsz, 3))
    for i in range(bsz):
        phi[i], gam_u[i], gam_y[i] = discretise_ref(lam[i], g_hat, dt)

    t_at, t_mid, t_next = _time_fns(dt)
    actuator_start, actuator = _actuator_ref(u_limits, du_max, dt)
    u_applied = actuator_start(bsz)

    def rhs(x1, x2, u, t):
        return x2, plant.f(p, x1, x2, t) + plant.g(p, x1, x2, t) * u + plant.d_star(p, t)

    x1 = x0a[:, 0].copy()
    x2 = x0a[:, 1].copy()
    z = np.stack([x1, x2, np.zeros(bsz)], axis=-1)

    def bad(a1, a2):
        return (
            ~(np.isfinite(a1) & np.isfinite(a2))
            | (np.abs(a1) > DIVERGENCE_BOUND)
            | (np.abs(a2) > DIVERGENCE_BOUND)
        )

    diverged = bad(x1, x2)
    # keep even an initially out-of-bounds loop finite so nothing downstream can make NaN
    x1 = np.where(diverged, 0.0, x1)
    x2 = np.where(diverged, 0.0, x2)
    z = np.where(diverged[:, None], 0.0, z)

    n_rec = n_steps // decimation
    z_rec = np.zeros((bsz, n_rec, 3))
    x1_rec = np.zeros((bsz, n_steps))
    u_rec = np.zeros((bsz, n_steps))
    u_cmd_rec = np.zeros((bsz, n_steps))
    iae = np.zeros(bsz)
    iac = np.zeros(bsz)
    iacd = np.zeros(bsz)
    iadee = np.zeros(bsz)
    u_prev = None

    h = dt
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        for step in range(n_steps):
            tk = t_at(step)
            if step % decimation == 0 and step // decimation < n_rec:
                z_rec[:, step // decimation] = z
            x1_rec[:, step] = x1

            # control from the estimate *before* this step's observer update
            u_cmd = (-k1 * z[:, 0] - k2 * z[:, 1] - z[:, 2]) / g_hat
            u = actuator(u_cmd, u_applied)  # what the actuator applies (§1.9)
            u_applied = u
            u_rec[:, step] = u
            u_cmd_rec[:, step] = u_cmd
            u_eso = u if observer_input == "applied" else u_cmd
            y = x1 + noise_a[:, step]

            d_true = plant.f(p, x1, x2, tk) + (plant.g(p, x1, x2, tk) - g_hat) * u + plant.d_star(p, tk)
            iae += np.abs(x1) * dt
            iac += np.abs(u) * dt
            iadee += np.abs(d_true - z[:, 2]) * dt
            if u_prev is not None:
                iacd += np.abs(u - u_prev)
            u_prev = u

            # classical RK4, u held (ZOH), time-varying terms at the stage times
            tm, tn = t_mid(step), t_next(step)
            a1, a2 = rhs(x1, x2, u, tk)
            b1, b2 = rhs(x1 + 0.5 * h * a1, x2 + 0.5 * h * a2, u, tm)
            c1, c2 = rhs(x1 + 0.5 * h * b1, x2 + 0.5 * h * b2, u, tm)
            d1, d2 = rhs(x1 + h * c1, x2 + h * c2, u, tn)
            x1n = x1 + (h / 6.0) * (a1 + 2.0 * b1 + 2.0 * c1 + d1)
            x2n = x2 + (h / 6.0) * (a2 + 2.0 * b2 + 2.0 * c2 + d2)

            zn = np.einsum("bij,bj->bi", phi, z) + gam_u * u_eso[:, None] + gam_y * y[:, None]

            newly = bad(x1n, x2n) | ~np.all(np.isfinite(zn), axis=-1) | ~np.isfinite(u)
            diverged = diverged | newly
            # freeze diverged loops at their last good state
            x1 = np.where(diverged, x1, x1n)
            x2 = np.where(diverged, x2, x2n)
            z = np.where(diverged[:, None], z, zn)

    inf = np.full(bsz, np.inf)
    criteria = {
        "IAE": np.where(diverged, inf, iae),
        "IAC": np.where(diverged, inf, iac),
        "IACD": np.where(diverged, inf, iacd),
        "IADEE": np.where(diverged, inf, iadee),
    }
    # u comes from the (always finite, frozen) estimate, so this is only a guard that keeps the
    # "nothing is NaN" promise even for user plants with odd f/g
    u_rec = np.nan_to_num(u_rec, nan=0.0, posinf=0.0, neginf=0.0)
    u_cmd_rec = np.nan_to_num(u_cmd_rec, nan=0.0, posinf=0.0, neginf=0.0)
    return {
        "criteria": criteria,
        "z_hat": z_rec,
        "diverged": diverged,
        "x1": x1_rec,
        "u": u_rec,
        "u_commanded": u_cmd_rec,
    }


# ----------------------------------------------------------------------------- first order


@dataclass(frozen=True)
class RefPlant1:
    """A first-order plant x1' = f + g u + d*  (docs/method.md §1.1).

    f(p, x1, t), g(p, x1, t) -> (B,); d_star(p, t) -> (B,).
    """

    name: str
    param_names: tuple[str, ...]
    g_hat: float
    f: Callable[[Params, Array, float], Array]
    g: Callable[[Params, Array, float], Array]
    d_star: Callable[[Params, float], Array]


def discretise_ref_order1(lambdas, g_hat: float, dt: float) -> tuple[Array, Array, Array]:
    """Exact ZOH of the two-state ESO of docs/method.md §1.4 for one loop.

    H = A2 - l c2^T with A2 = [[0, 1], [0, 0]], c2 = e1, b = [ĝ, 0], l1 = -(λ1 + λ2), l2 = λ1 λ2;
    [Φ Γu Γy] read off expm([[H, b, l], [0, 0, 0]] dt) (4x4).
    """
    lam1, lam2 = np.asarray(lambdas, dtype=np.float64).reshape(2)
    l = np.array([-(lam1 + lam2), lam1 * lam2])
    h = np.array([[-l[0], 1.0], [-l[1], 0.0]])
    m = np.zeros((4, 4))
    m[:2, :2] = h
    m[:2, 2] = [float(g_hat), 0.0]
    m[:2, 3] = l
    e = expm(m * dt)
    return e[:2, :2].copy(), e[:2, 2].copy(), e[:2, 3].copy()


def simulate_ref_order1(
    plant: RefPlant1,
    params: Mapping[str, object],
    lambdas,
    x0,
    noise=None,
    k: float = 4.0,
    n_steps: int = 10000,
    dt: float = 1e-3,
    decimation: int = 10,
    u_limits=None,
    du_max=None,
) -> dict:
    """B first-order closed loops, literally as docs/method.md §1 (discrete time as §1.4–§1.9).

    Args:
        lambdas: (B, 2) ESO eigenvalues; x0: (B, 1) initial x1; noise: (B, n_steps) or None.
        k: controller gain, u = (-k ẑ1 - ẑ2) / ĝ.
        u_limits, du_max: the actuator limits of docs/method.md §1.9, or None.

    Returns:
        dict: "criteria" name -> (B,) (+inf when diverged), "z_hat" (B, n_steps // decimation, 2),
        "diverged" (B,), "x1", "u" (B, n_steps; the applied input).
    """
    lam = np.atleast_2d(np.asarray(lambdas, dtype=np.float64))
    x0a = np.atleast_2d(np.asarray(x0, dtype=np.float64))
    if lam.shape[-1] != 2 or lam.ndim != 2:
        raise ValueError(f"lambdas must have shape (B, 2), got {lam.shape}")
    if x0a.shape[-1] != 1 or x0a.ndim != 2:
        raise ValueError(f"x0 must have shape (B, 1), got {x0a.shape}")
    p_arrays = {n: np.atleast_1d(np.asarray(params[n], dtype=np.float64)) for n in plant.param_names}
    bsz = max([lam.shape[0], x0a.shape[0]] + [v.shape[0] for v in p_arrays.values()])
    lam = np.broadcast_to(lam, (bsz, 2))
    p = {n: np.broadcast_to(v, (bsz,)).copy() for n, v in p_arrays.items()}
    noise_a = (
        np.zeros((bsz, n_steps))
        if noise is None
        else np.broadcast_to(np.asarray(noise, dtype=np.float64), (bsz, n_steps))
    )
    g_hat = float(plant.g_hat)
    mats = [discretise_ref_order1(lam[i], g_hat, dt) for i in range(bsz)]
    phi = np.stack([m[0] for m in mats])
    gam_u = np.stack([m[1] for m in mats])
    gam_y = np.stack([m[2] for m in mats])
    t_at, t_mid, t_next = _time_fns(dt)
    actuator_start, actuator = _actuator_ref(u_limits, du_max, dt)
    u_applied = actuator_start(bsz)

    def rhs(x1, u, t):
        return plant.f(p, x1, t) + plant.g(p, x1, t) * u + plant.d_star(p, t)

    x1 = np.broadcast_to(x0a[:, 0], (bsz,)).copy()
    z = np.stack([x1, np.zeros(bsz)], axis=-1)
    diverged = ~np.isfinite(x1) | (np.abs(x1) > DIVERGENCE_BOUND)
    n_rec = n_steps // decimation
    z_rec = np.zeros((bsz, n_rec, 2))
    x1_rec = np.zeros((bsz, n_steps))
    u_rec = np.zeros((bsz, n_steps))
    iae, iac, iacd, iadee = (np.zeros(bsz) for _ in range(4))
    u_prev = None
    h = dt
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        for step in range(n_steps):
            tk = t_at(step)
            if step % decimation == 0:
                z_rec[:, step // decimation] = z
            x1_rec[:, step] = x1
            u = actuator((-k * z[:, 0] - z[:, 1]) / g_hat, u_applied)
            u_applied = u
            u_rec[:, step] = u
            y = x1 + noise_a[:, step]
            d_true = plant.f(p, x1, tk) + (plant.g(p, x1, tk) - g_hat) * u + plant.d_star(p, tk)
            iae += np.abs(x1) * dt
            iac += np.abs(u) * dt
            iadee += np.abs(d_true - z[:, 1]) * dt
            if u_prev is not None:
                iacd += np.abs(u - u_prev)
            u_prev = u
            tm, tn = t_mid(step), t_next(step)
            a = rhs(x1, u, tk)
            b = rhs(x1 + 0.5 * h * a, u, tm)
            c = rhs(x1 + 0.5 * h * b, u, tm)
            d = rhs(x1 + h * c, u, tn)
            x1n = x1 + (h / 6.0) * (a + 2.0 * b + 2.0 * c + d)
            zn = np.einsum("bij,bj->bi", phi, z) + gam_u * u[:, None] + gam_y * y[:, None]
            newly = ~np.isfinite(x1n) | (np.abs(x1n) > DIVERGENCE_BOUND) | ~np.all(np.isfinite(zn), axis=-1)
            diverged = diverged | newly
            x1 = np.where(diverged, x1, x1n)
            z = np.where(diverged[:, None], z, zn)
    inf = np.full(bsz, np.inf)
    criteria = {
        name: np.where(diverged, inf, value)
        for name, value in zip(("IAE", "IAC", "IACD", "IADEE"), (iae, iac, iacd, iadee), strict=True)
    }
    return {"criteria": criteria, "z_hat": z_rec, "diverged": diverged, "x1": x1_rec, "u": u_rec}


# ----------------------------------------------------------------------------- noise


def truncnorm_std_factor(a: float = 3.0) -> float:
    """Standard deviation of a standard normal truncated to [-a, a] (a = 3 by docs/method.md §1.6).

    Var = 1 - 2 a φ(a) / (2 Φ(a) - 1) for the symmetric truncation; ≈ 0.98658 at a = 3.
    """
    pdf = math.exp(-0.5 * a * a) / math.sqrt(2.0 * math.pi)
    mass = math.erf(a / math.sqrt(2.0))  # = 2 Φ(a) - 1
    return math.sqrt(1.0 - 2.0 * a * pdf / mass)
