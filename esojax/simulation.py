"""Closed-loop simulation of plant + ESO + ADRC controller (docs/method.md §1.4–§1.7).

One loop is a pure function of ``(plant, params, lambdas, x0, sigma_n, k, key)``: a
``lax.scan`` over the recorded samples of ``ẑ`` (the decimated record comes straight out
of the scan), each running ``decimation`` unrolled steps of ``dt`` — 10 steps of 1 ms at
the paper's design; the plant's :class:`~esojax.design.Design` sets them. What does not depend on the loop
state (the sample's noise, d*(t) at the RK4 stage times) is computed per sample as one
vectorised op, outside the chain of steps. Batches are ``vmap`` of that function,
padded and sharded over the local devices. A plant with actuator limits (docs/method.md §1.9)
adds its limiter to the one step function; whether it has limits is static, so a plant without
them traces the loop it always had. Criteria arrays end in an axis of ``C`` =
:data:`~esojax.criteria.N_CRITERIA`, in :data:`~esojax.criteria.CRITERIA` order.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct
from numpy.typing import ArrayLike

from esojax import checks, parallel
from esojax.controller import control
from esojax.criteria import CRITERIA, N_CRITERIA, Accumulators
from esojax.noise import unit_noise_block
from esojax.observer import eso_increment, gains_of, zoh_integral
from esojax.plants import Plant, get_plant

__all__ = [
    "DEFAULT_CHUNK",
    "LoopResult",
    "LoopState",
    "Rollout",
    "actuator",
    "loop_keys",
    "rollout",
    "rollout_batch",
    "simulate",
    "trajectory",
]

DEFAULT_CHUNK = 16_384
#: Steps unrolled per scan iteration. Measured on a 2-core x86 CPU: 5 beats 1, 2 and 10
#: (at 10, XLA's fusion recomputes shared producers and throughput halves).
UNROLL = 5


class LoopState(NamedTuple):
    x: tuple  # the n plant states (x1, …, xn)
    z: tuple  # the n + 1 observer states (ẑ1, …, ẑ_{n+1})
    u_prev: jax.Array  # the input of the step before, for IACD (no jump at q = 0)
    acc: Accumulators
    diverged: jax.Array
    # The actuator's output of the step before, u_a,q−1 (u_a,−1 = 0), which its rate limit
    # starts from; None (no leaf: the carry of a loop without limits is what it always was).
    u_applied: jax.Array | None = None
    # With limits, `acc` sums one record period and `totals` = (sums (C,), compensations (C,))
    # adds the periods up with Kahan's compensation: a saturated actuator adds the same |u_a| dt,
    # or the same rate step, thousands of times, and float32 rounds each such addition to a large
    # sum the same way (IACD 9e-5 off on a loop at its rate limit 95 % of the time, summed plainly).
    totals: tuple | None = None


class StepRecord(NamedTuple):
    """Per-step signals kept only when a full-rate trajectory is asked for (``u``: the input the
    plant received, the applied one where the plant's actuator limits it)."""

    x1: jax.Array
    u: jax.Array
    d: jax.Array
    d_hat: jax.Array


class LoopResult(NamedTuple):
    """What :func:`rollout` returns, whether or not it records: ``criteria (C,)``, ``z_hat
    (T, n + 1)``, ``diverged ()`` and ``record`` (a :class:`StepRecord`, or ``None``); batched,
    each gains the leading axes."""

    criteria: jax.Array
    z_hat: jax.Array
    diverged: jax.Array
    record: StepRecord | None = None


def _rk4(plant: Plant, params, x: tuple, u, e, h):
    """One RK4 step of the chain of integrators ``x = (x1, …, xn)`` with ``u`` held.

    ``e = (e(t), e(t + dt/2), e(t + dt))``, the plant's exogenous signals at the stage
    times, come precomputed. Returns ``(x(t + dt), xn'(t_k))``.
    """

    def derivative(x, e):  # (x2, …, xn, f + g u + d*)
        accel = plant.f(params, *x, e) + plant.g(params, *x, e) * u + plant.d_star(params, e)
        return x[1:] + (accel,)

    def shifted(x, k, c):
        return tuple(xi + c * h * ki for xi, ki in zip(x, k, strict=True))

    e0, e_mid, e_end = e
    k1 = derivative(x, e0)
    k2 = derivative(shifted(x, k1, 0.5), e_mid)
    k3 = derivative(shifted(x, k2, 0.5), e_mid)
    k4 = derivative(shifted(x, k3, 1.0), e_end)
    new = tuple(
        xi + (h / 6.0) * (a + 2.0 * b + 2.0 * c + d) for xi, a, b, c, d in zip(x, k1, k2, k3, k4, strict=True)
    )
    return new, k1[-1]


def actuator(plant: Plant, u, u_before):
    """The input the actuator applies, ``u_a,q``, for the commanded ``u_q`` and its output of the
    step before ``u_before = u_a,q−1`` (docs/method.md §1.9): ``clip(u, low, high)``, then at most
    ``du_max · dt`` away from ``u_before``. Scalars or matching arrays; the plant's limits are static.

    Clipping the magnitude first keeps both limits: from a ``u_before`` within the range, the
    rate step towards a value within it stays within it.
    """
    if plant.u_limits is not None:
        u = jnp.clip(u, *plant.u_limits)
    if plant.du_max is not None:
        step = plant.du_max * plant.design.dt
        u = jnp.clip(u, u_before - step, u_before + step)
    return u


def actuator_start(plant: Plant, like):
    """``u_a,−1``, where the rate limit starts from: the actuator at rest, 0 (brought within the
    range where that excludes 0), shaped and typed as ``like``."""
    rest = jnp.zeros_like(like)
    return jnp.clip(rest, *plant.u_limits) if plant.u_limits is not None else rest


class _Loop(NamedTuple):
    """What every step of one loop shares: the plant (static) and its ``params``, the controller's
    gain ``k ()``, the observer's ``gains (n + 1,)`` and ``psi`` (docs/method.md §1.4), the noise's
    ``sigma_n ()`` and ``key``, the state's dtype and whether the steps are recorded (static)."""

    plant: Plant
    params: object
    k: jax.Array
    gains: jax.Array
    psi: jax.Array
    sigma_n: jax.Array
    key: jax.Array
    dtype: np.dtype
    record: bool


def rollout(
    plant: Plant,
    params,
    lambdas: jax.Array,
    x0: jax.Array,
    sigma_n: jax.Array,
    k: jax.Array,
    key: jax.Array,
    *,
    n_steps: int | None = None,
    record: bool = False,
):
    """One closed loop, pure and unbatched, on the plant's design (``dt``, decimation m).

    Args:
      plant: the plant (static), of order n.
      params: ``plant.params_type`` of scalars.
      lambdas: ``(n + 1,)`` observer eigenvalues, all < 0.
      x0: ``(n,)`` initial plant state; ``ẑ_0 = [x0, 0]``.
      sigma_n: scalar noise standard deviation (of the untruncated normal).
      k: scalar controller gain.
      key: this loop's PRNG key.
      n_steps: horizon in steps of ``dt``, a multiple of m; ``None``: the design's.
      record: also return the full-rate :class:`StepRecord` ``(n_steps,)`` each.

    Returns:
      :class:`LoopResult`: ``criteria (C,)``, ``z_hat (n_steps // m, n + 1)``, ``diverged ()``
      and, with ``record``, the step record. Diverged loops are frozen at their last bounded
      state and report ``+inf`` criteria; nothing is NaN.
    """
    design = plant.design
    n_steps = design.n_steps if n_steps is None else n_steps
    gains = gains_of(lambdas)
    psi = zoh_integral(lambdas, design.dt, design.zoh_squarings)
    loop = _Loop(plant, params, k, gains, psi, sigma_n, key, x0.dtype, record)
    init = _initial_state(loop, x0)
    samples = jnp.arange(n_steps // design.decimation)
    final, (z_hat, rec) = jax.lax.scan(functools.partial(_sample, loop), init, samples)
    return _loop_result(plant, final, z_hat, rec if record else None)


def _within(x: tuple, bound: float) -> jax.Array:
    """``()`` bool: every state of ``x`` (n scalars) within ``bound``; ``~(|x| <= bound)`` also
    catches NaN."""
    ok = jnp.abs(x[0]) <= bound
    for xi in x[1:]:
        ok = ok & (jnp.abs(xi) <= bound)
    return ok


def _initial_state(loop: _Loop, x0: jax.Array) -> LoopState:
    """The state at q = 0 from ``x0 (n,)``: ``ẑ_0 = [x0, 0]``, zero sums and, with actuator limits,
    the actuator at rest (``u_a,−1``) and zero Kahan totals ``(C,)`` each."""
    plant = loop.plant
    x = tuple(x0[i] for i in range(plant.order))
    z = x + (jnp.zeros_like(x[0]),)
    u0 = control(z, loop.k, plant.g_hat)
    u_applied = None
    if plant.limited:
        u_applied = actuator_start(plant, u0)
        # IACD has no jump at q = 0 (u_prev = u_a,0); the rate limit starts from u_a,−1.
        u0 = actuator(plant, u0, u_applied)
    return LoopState(
        x=x,
        z=z,
        u_prev=u0,
        acc=Accumulators.zeros_like(x[0]),
        diverged=~_within(x, plant.design.divergence_bound),
        u_applied=u_applied,
        totals=_zero_totals(loop.dtype) if plant.limited else None,
    )


def _zero_totals(dtype) -> tuple:
    """Kahan's ``(sums, compensations)`` at the start, ``(C,)`` zeros each."""
    return jnp.zeros(N_CRITERIA, dtype), jnp.zeros(N_CRITERIA, dtype)


def _sample_inputs(loop: _Loop, index: jax.Array) -> tuple:
    """What does not depend on the loop state, for the m steps of sample ``index ()``: the
    measurement noise ``(m,)`` and the plant's exogenous signals at the three RK4 stage times of
    each step (``(m,)`` leaves each)."""
    plant, params = loop.plant, loop.params
    m, dt, rate = plant.design.decimation, plant.design.dt, plant.design.steps_per_second
    measurement_noise = loop.sigma_n * unit_noise_block(loop.key, index, loop.dtype, m)
    half_steps = (2 * index * m + jnp.arange(2 * m + 1)).astype(loop.dtype)
    # k / rate, with a whole rate, keeps boundary times such as 2.5 s exact.
    times = half_steps / (2 * rate) if rate is not None else half_steps * (dt / 2)
    e_half = plant.exogenous(params, times)
    stages = tuple(jax.tree.map(lambda a, i=i: a[i : i + 2 * m : 2], e_half) for i in range(3))
    return measurement_noise, stages


def _sample(loop: _Loop, s: LoopState, index: jax.Array):
    """The m steps of sample ``index ()``: the state after them and ``(ẑ (n + 1,)`` at the sample's
    start, the steps' :class:`StepRecord` ``(m,)`` or ``None)``. With actuator limits the period's
    sums ``(C,)`` are added to the Kahan totals."""
    plant = loop.plant
    measurement_noise, stages = _sample_inputs(loop, index)
    z = jnp.stack(s.z)
    if plant.limited:
        s = s._replace(acc=Accumulators.zeros_like(s.acc.sums[0]))
    s, rec = jax.lax.scan(functools.partial(_step, loop), s, (measurement_noise, stages), unroll=UNROLL)
    if plant.limited:
        s = s._replace(totals=_compensated_add(s.totals, s.acc.stack()))
    return s, (z, rec)


def _step(loop: _Loop, s: LoopState, inputs):
    """One step of ``dt`` from ``inputs = (noise (), e at the three stage times)``: the next state
    (frozen once diverged) and, when recording, the step's :class:`StepRecord` of scalars."""
    plant, dt, g_hat = loop.plant, loop.plant.design.dt, loop.plant.g_hat
    noise, e = inputs
    y = s.x[0] + noise
    u = control(s.z, loop.k, g_hat)
    if plant.limited:  # static: a family without limits traces the loop it always had
        # Plant, observer, d and the criteria all see what the actuator applied.
        u = actuator(plant, u, s.u_applied)
    x_next, accel0 = _rk4(plant, loop.params, s.x, u, e, dt)
    d = accel0 - g_hat * u  # f + (g - g_hat) u + d*
    dz = eso_increment(loop.psi, loop.gains, g_hat, s.z, u, y)
    diverged = s.diverged | ~_within(x_next, plant.design.divergence_bound)
    keep = lambda new, old: jnp.where(diverged, old, new)  # noqa: E731
    nxt = LoopState(
        x=tuple(keep(a, b) for a, b in zip(x_next, s.x, strict=True)),
        z=tuple(keep(zi + dzi, zi) for zi, dzi in zip(s.z, dz, strict=True)),
        u_prev=u,
        acc=s.acc.add(s.x[0], u, s.u_prev, d, s.z[-1], dt),
        diverged=diverged,
        u_applied=u if plant.limited else None,
        totals=s.totals,
    )
    return nxt, (StepRecord(s.x[0], u, d, s.z[-1]) if loop.record else None)


def _loop_result(plant: Plant, final: LoopState, z_hat: jax.Array, rec: StepRecord | None) -> LoopResult:
    """The loop's :class:`LoopResult` from its final state, ``z_hat (T, n + 1)`` and the
    samples' records ``(T, m)`` each (``None``: not recorded), flattened to ``(n_steps,)``."""
    sums = final.totals[0] if plant.limited else final.acc.stack()
    criteria = jnp.where(final.diverged, jnp.inf, sums)
    steps = None if rec is None else jax.tree.map(lambda r: r.reshape(-1), rec)
    return LoopResult(criteria, z_hat.reshape(-1, plant.n_lambdas), final.diverged, steps)


def _compensated_add(totals: tuple, x: jax.Array) -> tuple:
    """Kahan's ``sum + x`` for ``totals = (sum, compensation)`` (each ``(C,)``): the low-order bits
    each addition drops are carried into the next, so the error does not grow with the count."""
    total, compensation = totals
    y = x - compensation
    new = total + y
    return new, (new - total) - y


@functools.partial(jax.jit, static_argnames=("plant", "n_steps", "record"))
def rollout_batch(plant, params, lambdas, x0, sigma_n, k, keys, *, n_steps=None, record=False):
    """:func:`rollout` over a leading batch axis ``B`` of every argument but ``plant``.

    Shapes (plant of order n): params leaves ``(B,)``, lambdas ``(B, n + 1)``, x0 ``(B, n)``,
    sigma_n, k ``(B,)``, keys ``(B,)``; returns criteria ``(B, C)``, z_hat
    ``(B, n_steps // m, n + 1)``, diverged ``(B,)``.
    """
    one = functools.partial(rollout, plant, n_steps=n_steps, record=record)
    return jax.vmap(one)(params, lambdas, x0, sigma_n, k, keys)


@jax.jit
def _fold_in_each(key, indices):
    return jax.vmap(jax.random.fold_in, (None, 0))(key, indices)


def loop_keys(seed: int, indices: np.ndarray) -> jax.Array:
    """Key of loop ``i``: ``fold_in(key(seed), i)``, independent of batch size and order."""
    return _fold_in_each(jax.random.key(seed), jnp.asarray(indices, jnp.uint32))


@struct.dataclass
class Rollout:
    """Result of :func:`simulate` for a batch of shape ``S``.

    Attributes:
      criteria: ``{name: (*S,)}`` for each name of :data:`~esojax.criteria.CRITERIA`; ``+inf``
        where diverged.
      z_hat: ``(*S, T, n + 1)``: ``ẑ_q`` at the record rate, q = 0, m, 2m, … (the paper's design:
        T = 1000 samples at 100 Hz, q = 0, 10, …, 9990).
      diverged: ``(*S,)`` bool.
    """

    criteria: dict
    z_hat: np.ndarray
    diverged: np.ndarray

    @property
    def criteria_array(self) -> np.ndarray:
        """``(*S, C)`` in :data:`esojax.criteria.CRITERIA` order."""
        return np.stack([self.criteria[n] for n in CRITERIA], axis=-1)


def simulate(
    plant: Plant | str,
    params: Mapping[str, ArrayLike] | ArrayLike,
    lambdas: ArrayLike,
    x0: ArrayLike,
    *,
    sigma_n: ArrayLike = 0.0,
    seed: int = 0,
    k: ArrayLike | None = None,
    common_noise: bool = False,
    n_steps: int | None = None,
    chunk_size: int = DEFAULT_CHUNK,
) -> Rollout:
    """Simulate closed loops, batched over the broadcast leading axes ``S`` of the inputs.

    Args:
      plant: ``"ns"``, ``"m1d"``, ``"module:attribute"`` or a :class:`~esojax.plants.Plant`.
      params: ``{name: (...)}`` or an array ``(..., P)`` in ``plant.param_names`` order.
      lambdas: ``(..., n + 1)`` observer eigenvalues, each < 0 (n = ``plant.order``: 3 for the
        paper's second-order plants, 2 for a first-order one).
      x0: ``(..., n)`` initial plant state.
      sigma_n: ``(...)`` measurement-noise standard deviation, ≥ 0.
      seed: loop ``i`` (row-major index in ``S``) draws its noise from ``(seed, i)``
        only; with ``common_noise`` every loop uses loop 0's noise.
      k: ``(...)`` controller gain, > 0 (``k1 = k²``, ``k2 = 2k``); ``None``: the design's.
      n_steps: horizon in steps of ``dt`` (a positive multiple of the design's decimation m);
        ``None``: the design's (10 000 for the paper's).
      chunk_size: loops per compiled call (rounded up to whole SIMD lanes per device);
        bounds memory for large batches.

    Returns:
      A :class:`Rollout` of NumPy arrays.

    Raises:
      ValueError: naming the argument, for an unknown plant, λ ≥ 0, NaN/inf,
        shapes that do not fit or broadcast, σn < 0, k ≤ 0 or an empty batch.
    """
    plant, flat, shape, key_data = _validated_batch(
        plant, params, lambdas, x0, sigma_n, seed, k, common_noise, n_steps, chunk_size
    )
    return _rollout(run_batches(plant, flat, key_data, n_steps, chunk_size), shape)


def trajectory(
    plant: Plant | str,
    params: Mapping[str, ArrayLike] | ArrayLike,
    lambdas: ArrayLike,
    x0: ArrayLike,
    *,
    sigma_n: ArrayLike = 0.0,
    seed: int = 0,
    k: ArrayLike | None = None,
    n_steps: int | None = None,
) -> tuple[Rollout, StepRecord]:
    """:func:`simulate` plus the full-rate signals ``x1, u, d, d̂`` of shape ``(*S, n_steps)``.

    Meant for plots of a few loops: the record costs ``16 · n_steps`` bytes per loop.
    """
    plant, flat, shape, key_data = _validated_batch(
        plant, params, lambdas, x0, sigma_n, seed, k, False, n_steps, DEFAULT_CHUNK
    )
    n_steps = plant.design.n_steps if n_steps is None else n_steps
    result = run_batches(plant, flat, key_data, n_steps, DEFAULT_CHUNK, record=True)
    return _rollout(result, shape), StepRecord(*(r.reshape(shape + (n_steps,)) for r in result.record))


def _rollout(result: LoopResult, shape: tuple[int, ...]) -> Rollout:
    """Flat batch results ``(n, ...)`` -> a :class:`Rollout` of batch shape ``shape``."""
    return Rollout(
        criteria={name: result.criteria[:, i].reshape(shape) for i, name in enumerate(CRITERIA)},
        z_hat=result.z_hat.reshape(shape + result.z_hat.shape[1:]),
        diverged=result.diverged.reshape(shape),
    )


def _validated_batch(plant, params, lambdas, x0, sigma_n, seed, k, common_noise, n_steps, chunk_size):
    """Check every argument (``ValueError`` naming it) and flatten the batch to ``n`` loops."""
    plant = get_plant(plant)
    params = checks.plant_params(plant, params)
    lambdas = checks.hurwitz_lambdas(lambdas, size=plant.n_lambdas)
    x0 = checks.finite_array("x0", x0, (plant.order,))
    sigma_n = checks.non_negative("sigma_n", sigma_n)
    k = checks.positive("k", plant.design.k if k is None else k)
    if not isinstance(seed, (int, np.integer)) or isinstance(seed, bool):
        raise ValueError(f"seed must be an integer, got {seed!r}")
    m = plant.design.decimation
    if n_steps is not None and (n_steps <= 0 or n_steps % m):
        raise ValueError(f"n_steps must be a positive multiple of {m}, got {n_steps}")
    if chunk_size <= 0:
        raise ValueError(f"chunk_size must be positive, got {chunk_size}")
    shape = checks.batch_shape(
        params=params.shape[:-1],
        lambdas=lambdas.shape[:-1],
        x0=x0.shape[:-1],
        sigma_n=sigma_n.shape,
        k=k.shape,
    )
    n = int(np.prod(shape))
    dtype = jnp.zeros(()).dtype  # float32 unless jax_enable_x64
    flat = {
        "params": np.broadcast_to(params, shape + params.shape[-1:]).reshape(n, -1),
        "lambdas": np.broadcast_to(lambdas, shape + lambdas.shape[-1:]).reshape(n, -1),
        "x0": np.broadcast_to(x0, shape + x0.shape[-1:]).reshape(n, -1),
        "sigma_n": np.broadcast_to(sigma_n, shape).reshape(n),
        "k": np.broadcast_to(k, shape).reshape(n),
    }
    flat = {name: a.astype(dtype) for name, a in flat.items()}
    indices = np.zeros(n, np.uint32) if common_noise else np.arange(n, dtype=np.uint32)
    return plant, flat, shape, np.asarray(jax.random.key_data(loop_keys(seed, indices)))


def run_batches(
    plant: Plant,
    flat: dict,
    key_data,
    n_steps: int,
    chunk_size: int,
    record: bool = False,
    min_size: int = 1,
):
    """Run flattened inputs ``{params (n, P), lambdas (n, o + 1), x0 (n, o), sigma_n (n,), k (n,)}``
    (o: the plant's order)
    in chunks of at most ``chunk_size`` loops (each chunk padded to one compiled size and
    sharded over the devices); loop ``j`` draws its noise from the key ``key_data[j] (2,)``.

    Returns a :class:`LoopResult` of NumPy ``criteria (n, C)``, ``z_hat (n, n_steps // m, o + 1)``,
    ``diverged (n,)`` and, with ``record``, the :class:`StepRecord` of ``(n, n_steps)`` arrays. Chunks are
    padded to at least ``min_size`` loops, so callers with ragged batches (the last shard of
    a dataset) reuse one compiled size instead of compiling another.
    """
    n = len(key_data)
    n_steps = plant.design.n_steps if n_steps is None else n_steps
    size = parallel.padded_size(max(min(n, chunk_size), min(min_size, chunk_size)))
    outputs = []
    for start in range(0, n, size):
        stop = min(start + size, n)
        chunk = parallel.pad_batch(
            {name: a[start:stop] for name, a in flat.items()} | {"key": key_data[start:stop]}, size
        )
        keys = jax.random.wrap_key_data(chunk.pop("key"))
        args = parallel.shard_batch(
            (
                plant.params_from_array(chunk["params"]),
                chunk["lambdas"],
                chunk["x0"],
                chunk["sigma_n"],
                chunk["k"],
                keys,
            )
        )
        result = rollout_batch(plant, *args, n_steps=n_steps, record=record)
        n_real = stop - start
        outputs.append(jax.tree.map(lambda r, n_real=n_real: np.asarray(r)[:n_real], result))
    return jax.tree.map(lambda *parts: np.concatenate(parts), *outputs)
