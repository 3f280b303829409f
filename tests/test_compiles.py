"""Counting the XLA programs a job builds (`ag2jax.eval.compiles`)."""

import jax
import jax.numpy as jnp

from ag2jax.eval import compiles


def test_a_new_program_counts_once_and_a_reused_one_not():
    compiles.counts()  # starts counting
    f = jax.jit(lambda x: jnp.sin(x) * 1.618033 + jnp.cos(x) * 2.7182818)
    before = compiles.counts()
    f(jnp.ones(3)).block_until_ready()
    first = compiles.counts() - before
    assert first.programs >= 1 and 0 <= first.cached <= first.programs
    assert first.compiled + first.cached == first.programs and first.seconds >= 0.0
    mid = compiles.counts()
    f(jnp.zeros(3)).block_until_ready()  # same shapes: the executable is reused, no program
    assert (compiles.counts() - mid).programs == 0
    f(jnp.zeros(5)).block_until_ready()  # new shapes: a new program
    assert (compiles.counts() - mid).programs >= 1
    assert "XLA compile(s)" in first.describe()
