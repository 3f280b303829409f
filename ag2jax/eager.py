"""Computing a value once, now, as one XLA program, also while a program is being traced.

Some values are constants of every program that uses them: the start state's reward entries
(its frame rendered and embedded), a fixed camera's rays and the static scene layer cast
along them. Computed under ``jax.ensure_compile_time_eval`` operation by operation, each
operation is a program of its own (about 150 of a Table I run's ~240, most of them new for
each task, each a GPU compile or a persistent-cache read). Here instead

    now(fn, *args) = jit(fn)(*args)   under ensure_compile_time_eval

builds ``fn`` as one program and runs it at once; called while an outer program is being
traced, the result is a concrete array, a constant of that program. Inside ``fn``'s own
trace a sub-expression of constants alone (closed-over arrays, not ``args``) is still
evaluated eagerly, one program per operation: pass the arrays ``fn`` computes on as
``args``. Every input, passed or closed over, must be concrete for the result to be
(``traced(...)`` says whether a tree holds a tracer; where it does, the caller stages ``fn``
into the program instead).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import jax


def traced(*trees: Any) -> bool:
    """Whether any leaf of ``trees`` is a tracer (a value of a program being traced)."""
    return any(isinstance(x, jax.core.Tracer) for x in jax.tree.leaves(trees))


def now(fn: Callable[..., Any], *args: Any) -> Any:
    """``fn(*args)`` as one program, run now (see the module docstring); ``args`` concrete
    arrays (numpy or jax), ``fn``'s closure without tracers."""
    with jax.ensure_compile_time_eval():
        return jax.jit(fn)(*args)


__all__ = ["now", "traced"]
