"""A twin identified from the basic experiment alone, scored zero-shot beside the universal estimator.

    python experiments/universal/limit/twin.py --truth DIR --out DIR --families ns ...

The recording's ẑ3 estimates the total disturbance F = f(x) + (g − ĝ) u + d*(t). A ridge
regression of ẑ3 on state features of (ẑ1, ẑ2) and a time basis (so that a load is not read as
state dependence) splits it into a state part θ·φ(x) and a residual r(t), which is replayed as
the load. The twin ``x1'' = θ·φ(x) + r(t) + ĝ u`` is then simulated at every grid candidate
(canonical units, the candidate's loop from x0) and its criteria used as predictions.
"""

import argparse
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

REPO = Path(__file__).resolve().parents[3]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "experiments/universal/broad"))

from score import SEED, kept_truth  # noqa: E402

import esojax  # noqa: E402
from esojax.plants.base import Plant  # noqa: E402
from esojax.simulation import loop_keys, rollout_batch  # noqa: E402
from esojax.trust import basic_experiments  # noqa: E402
from esojax.tuning import candidates  # noqa: E402

CANONICAL = esojax.get_plant("universal2").design
T = 1000
TIMES = np.arange(T) / CANONICAL.record_rate
N_STATE = 7


def state_features(x1, x2, xp=jnp):
    return xp.stack(
        [x1, x2, x1**3, x2 * xp.abs(x2), x2 * x2, xp.tanh(x2 / 0.05), xp.tanh(x2 / 0.01)], axis=-1
    )


def time_features(t):
    freqs = np.arange(1, 11) * 0.1
    cols = [np.ones_like(t), t / 10.0]
    cols += [np.cos(2 * np.pi * f * t) for f in freqs] + [np.sin(2 * np.pi * f * t) for f in freqs]
    return np.stack(cols, axis=-1)


def identify(z: np.ndarray, lag: int, ridge: float, skip: int = 15) -> tuple[np.ndarray, np.ndarray]:
    """``(θ (N_STATE,), r (T,))`` from canonical ẑ ``(T, 3)``; F(t) read as ẑ3(t + lag); the
    first ``skip`` samples (the observer's peaking) left out of the fit."""
    f = np.concatenate([z[lag:, 2], np.full(lag, z[-1, 2])])
    phi = state_features(z[:, 0], z[:, 1], np)
    a = np.concatenate([phi, time_features(TIMES)], axis=1)
    scale = np.maximum(a[skip:].std(axis=0), 1e-6)
    scale[len(phi.T) :] = 1.0
    an = a[skip:] / scale
    coef = np.linalg.solve(an.T @ an + ridge * np.eye(a.shape[1]), an.T @ f[skip:]) / scale
    theta = coef[:N_STATE]
    return theta, f - phi @ theta


@struct.dataclass
class TwinParams:
    theta: jax.Array
    r: jax.Array


def _f(p, x1, x2, e):
    return state_features(x1, x2) @ p.theta


TWIN = Plant(
    name="twin",
    params_type=TwinParams,
    f=_f,
    g=lambda p, x1, x2, e: jnp.ones_like(x1),
    d_star=lambda p, e: e,
    exogenous=lambda p, t: jnp.interp(t, jnp.asarray(TIMES), p.r),
    g_hat=1.0,
    param_ranges={"theta": (-1.0, 1.0), "r": (-1.0, 1.0)},
    x0_range=(-1.0, 1.0),
    sigma_n_range=(0.0, 0.05),
    design=CANONICAL,
)


def twin_criteria(theta, r, cands, x0, sigma_n, seed) -> np.ndarray:
    m = len(cands)
    params = TwinParams(jnp.broadcast_to(theta, (m, N_STATE)), jnp.broadcast_to(r, (m, T)))
    out = rollout_batch(
        TWIN,
        params,
        jnp.asarray(cands, jnp.float32),
        jnp.broadcast_to(jnp.asarray(x0, jnp.float32), (m, 2)),
        jnp.full(m, sigma_n, jnp.float32),
        jnp.full(m, CANONICAL.k, jnp.float32),
        loop_keys(seed, np.zeros(m, np.int64)),
    )
    return np.asarray(out[0], np.float64)


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--truth", type=Path, required=True)
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--families", nargs="+", required=True)
    p.add_argument("--lag", type=int, default=12)
    p.add_argument("--ridge", type=float, default=10.0)
    a = p.parse_args()
    a.out.mkdir(parents=True, exist_ok=True)
    cands_c = candidates(None, CANONICAL, 3)
    for family in a.families:
        plant, units, in_units, drawn, study = kept_truth(family, a.truth)
        cands_u = candidates(None, in_units.design, 3)
        assert np.allclose(units.lambdas_from_canonical(cands_c), cands_u, rtol=1e-5)
        z, sigma, x_test0, x0 = basic_experiments(in_units, drawn, SEED)
        twin = np.zeros_like(study["true"])
        thetas = []
        for i in range(len(drawn)):
            zc = np.asarray(units.z_hat_to_canonical(z[i]), np.float64)
            theta, r = identify(zc, a.lag, a.ridge)
            thetas.append(theta)
            sigma_c = float(units.sigma_n_to_canonical(sigma[i]))
            crit = twin_criteria(theta, r, cands_c, units.states_to_canonical(x0[i]), sigma_c, i)
            twin[i] = units.criteria_from_canonical(crit)
        np.savez(a.out / f"{plant.name}-lag{a.lag}.npz", twin=twin, theta=np.array(thetas))
        print(plant.name, "done", flush=True)


if __name__ == "__main__":
    main()
