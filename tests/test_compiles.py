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


def test_a_thread_counts_only_its_own_programs():
    """``counts(thread=True)``: the programs this thread asked for, not another thread's (a
    Table I run beside the next task's compile ahead); the process-wide count has both."""
    import threading

    compiles.counts()
    g = jax.jit(lambda x: jnp.tanh(x) * 0.577215 - x * 1.202056)
    mine, everyone = compiles.counts(thread=True), compiles.counts()
    t = threading.Thread(target=lambda: g(jnp.ones(7)).block_until_ready())
    t.start()
    t.join()
    assert (compiles.counts(thread=True) - mine).programs == 0
    assert (compiles.counts() - everyone).programs >= 1
    g(jnp.ones(11)).block_until_ready()
    assert (compiles.counts(thread=True) - mine).programs >= 1
