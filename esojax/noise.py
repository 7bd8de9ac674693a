"""Measurement noise: ``n_k = σn ξ_k``, ξ standard normal truncated to [-3, 3] (docs/method.md §1.6).

Noise is drawn per recorded sample, ``decimation`` steps at a time (10 at the paper's design),
keyed by ``fold_in(loop_key, j)`` for sample j, so the noise at step q depends on the loop's
key, q and the design alone (not on the horizon or the batch), and no array larger than
``(batch, decimation)`` is ever materialised.

In float64 (``jax_enable_x64``) each draw takes a 64-bit word, two 32-bit words of the same
stream: the same truncated normal distribution, other numbers than float32's draws.

The bits come from threefry-2x32 with the classic counter layout (one hash yields two
32-bit words), registered as a PRNG implementation of its own through
``jax.extend.random``. JAX's default "partitionable" layout spends one hash per word and
64-bit counter arithmetic on top: on CPU it draws a block about 3x slower, and noise
would be the largest single cost of a simulated step. The stream is the same generator
JAX used by default until 0.5, and the choice does not depend on any global flag.
"""

import functools
import math

import jax
import jax.extend.random as jex_random
import jax.numpy as jnp
from jax import lax

__all__ = ["unit_noise"]

BLOCK = 10
BOUND = 3.0


def _paired_bits(key: jax.Array, bit_width: int, shape: tuple[int, ...]) -> jax.Array:
    """``shape`` words of ``bit_width`` bits; a 64-bit word (float64 noise, ``jax_enable_x64``)
    is two consecutive 32-bit words of the same stream, high then low."""
    if bit_width not in (32, 64):
        raise ValueError(f"esojax's noise generator draws 32- or 64-bit words, not {bit_width}-bit ones")
    size = math.prod(shape) * (bit_width // 32)
    counts = lax.iota(jnp.uint32, size + size % 2)  # threefry_2x32 hashes counts in pairs
    words = jex_random.threefry_2x32(key, counts)[:size]
    if bit_width == 32:
        return words.reshape(shape)
    pairs = words.reshape(-1, 2).astype(jnp.uint64)
    return ((pairs[:, 0] << 32) | pairs[:, 1]).reshape(shape)


_THREEFRY = jex_random.threefry_prng_impl
PAIRED_THREEFRY = jex_random.define_prng_impl(
    key_shape=(2,),
    seed=_THREEFRY.seed,
    split=_THREEFRY.split,
    random_bits=_paired_bits,
    fold_in=_THREEFRY.fold_in,
    name="esojax_paired_threefry",
    tag="ept",
)


def unit_noise_block(key: jax.Array, index, dtype=jnp.float32, size: int = BLOCK) -> jax.Array:
    """ξ ``(size,)`` for steps ``[size·index, size·(index+1))`` of the loop with ``key``.

    ``size`` is the design's decimation (steps per recorded sample): 10 at the paper's.
    """
    block_key = jax.random.fold_in(key, index)
    paired = jax.random.wrap_key_data(jax.random.key_data(block_key), impl=PAIRED_THREEFRY)
    return jax.random.truncated_normal(paired, -BOUND, BOUND, (size,), dtype)


def unit_noise(key: jax.Array, n_steps: int, dtype=jnp.float32, size: int = BLOCK) -> jax.Array:
    """ξ ``(n_steps,)`` of the loop with ``key`` (``n_steps`` a multiple of ``size``)."""
    block = functools.partial(unit_noise_block, dtype=dtype, size=size)
    blocks = jax.vmap(block, (None, 0))(key, jnp.arange(n_steps // size))
    return blocks.reshape(-1)
