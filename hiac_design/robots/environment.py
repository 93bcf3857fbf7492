"""The environment every robot plant shares, and the integrator it is stepped with.

The environment of every run is one column of :data:`ENV_ROWS` rows (its mass, damper,
spring, rest position, then the contact); :func:`in_contact` is what acts at an axis position
(docs/models.md, section 4), for numpy or casadi alike; :func:`rk4_held` is the classical RK4
with the input held over the interval; :func:`compiled` makes a casadi Function, compiled when
the machine has a C compiler, the machine code cached on disk (:func:`cache_dir`) so that a
second process loads what the first compiled.
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import tempfile
from pathlib import Path

import numpy as np

__all__ = ["ENV_ROWS", "cache_dir", "compiled", "env_rows", "in_contact", "rk4_held"]

# The environment of every run, one column each: H_m, C_m, G_m, a_c (its rest position along
# the axis), then the contact: 0 attached (bilateral, the mass riding on the end effector) or
# 1 unilateral, and the side the environment lies on (+1: toward +axis of a_c).
ENV_ROWS = 6


def env_rows(env) -> np.ndarray:
    """``env`` with the contact rows (attached, side +1) added where only the first four are
    given."""
    env = np.asarray(env, dtype=float)
    if env.shape[0] == ENV_ROWS:
        return env
    pad = np.zeros((ENV_ROWS - env.shape[0], *env.shape[1:]))
    pad[-1] = 1.0  # the side
    return np.concatenate([env, pad])


def in_contact(env, a, ad, lib=np):
    """(H_m, C_m, G_m, a_c) acting at the axis position ``a`` and velocity ``ȧ``: the
    environment's own for an attached contact; for a unilateral one the same while the end
    effector presses into it — penetration p = s (a − a_c) > 0 and the spring–damper force
    G_m p + C_m ṗ pushing (> 0) — and zero otherwise (the complementarity of the contact: it
    pushes, never pulls). ``lib``: numpy, or casadi for symbolic a."""
    Hm, Cm, Gm, ac, uni, side = (env[i] for i in range(ENV_ROWS))
    p = side * (a - ac)
    push = Gm * p + Cm * side * ad
    if lib is np:
        on = np.where(uni > 0, (p > 0) & (push > 0), True).astype(float)
    else:
        on = 1 - uni + uni * (p > 0) * (push > 0)
    return on * Hm, on * Cm, on * Gm, ac


def compiled(name, inputs, outputs, jit: bool | str):
    """A casadi Function, compiled to machine code by the system's C compiler when asked
    (``jit``: True for -O1, or the flag) and there is one (several times faster than casadi's
    virtual machine), else interpreted. The machine code is cached on disk
    (:func:`cache_dir`), keyed by the function's own serialised expression graph, the flag,
    the compiler and casadi's version, so a second process loads it instead of compiling
    again; an entry whose bytes are not the ones written (a stale or corrupt file) is
    rebuilt, never loaded."""
    import casadi as ca

    f = ca.Function(name, inputs, outputs)
    if not jit:
        return f
    try:
        return _cached(f, jit if isinstance(jit, str) else "-O1")
    except (OSError, RuntimeError, subprocess.SubprocessError):
        return f  # no compiler (or no cache folder to write): same numbers, slower


def cache_dir() -> Path:
    """Where compiled casadi code is kept: ``$HIAC_DESIGN_CACHE``, else
    ``$XDG_CACHE_HOME/hiac-design/casadi`` (``~/.cache`` by default)."""
    root = os.environ.get("HIAC_DESIGN_CACHE")
    if root:
        return Path(root)
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / \
        "hiac-design" / "casadi"


def _compiler() -> str:
    return os.environ.get("CC") or "cc"


def _cached(f, flag: str):
    """``f`` as a shared library from the cache, built into it first where absent or not
    the bytes recorded beside it."""
    import casadi as ca

    key = hashlib.sha256("\0".join((f.serialize(), flag, _compiler(), ca.__version__))
                         .encode()).hexdigest()[:32]
    folder = cache_dir()
    so = folder / f"{f.name()}-{key}.so"
    digest = so.with_suffix(".sha256")
    if so.is_file() and digest.is_file() and \
            hashlib.sha256(so.read_bytes()).hexdigest() == digest.read_text().strip():
        try:
            return _loaded(f, so)
        except RuntimeError:
            pass  # it loads no such function: rebuilt below
    from .._outputs import write_file

    folder.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        stem = f"{f.name()}_{key}"
        gen = ca.CodeGenerator(f"{stem}.c", {"with_header": False})
        gen.add(f)
        gen.generate(tmp + os.sep)
        built = Path(tmp) / f"{stem}.so"
        subprocess.run([_compiler(), flag, "-shared", "-fPIC", "-o", str(built),
                        str(Path(tmp) / f"{stem}.c"), "-lm"], check=True,
                       capture_output=True, timeout=1800)
        data = built.read_bytes()
    # each written atomically, the library first: a digest never names bytes not there
    write_file(so, data, mode=0o755)
    write_file(digest, hashlib.sha256(data).hexdigest())
    return _loaded(f, so)


def _loaded(f, so: Path):
    """The library's function, refused (RuntimeError) unless its inputs and outputs are
    ``f``'s."""
    import casadi as ca

    g = ca.external(f.name(), str(so))
    same = g.n_in() == f.n_in() and g.n_out() == f.n_out() and all(
        g.sparsity_in(i) == f.sparsity_in(i) for i in range(f.n_in())) and all(
        g.sparsity_out(i) == f.sparsity_out(i) for i in range(f.n_out()))
    if not same:
        raise RuntimeError(f"{so} is not {f.name()}")
    return g


def rk4_held(acc, q, v, h: float, steps: int):
    """``steps`` classical RK4 steps of h on q̈ = acc(q, q̇), the input held (numbers, numpy or
    casadi expressions alike)."""
    for _ in range(steps):
        k1q, k1v = v, acc(q, v)
        k2q = v + 0.5 * h * k1v
        k2v = acc(q + 0.5 * h * k1q, k2q)
        k3q = v + 0.5 * h * k2v
        k3v = acc(q + 0.5 * h * k2q, k3q)
        k4q = v + h * k3v
        k4v = acc(q + h * k3q, k4q)
        q = q + h / 6 * (k1q + 2 * k2q + 2 * k3q + k4q)
        v = v + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
    return q, v
