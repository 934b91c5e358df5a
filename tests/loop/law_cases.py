"""What the switching-law tests share: their random loops (built with obdsmc's design and model, unlike
``numerics``), the disturbance's effect on ``s``, the double integrator, per-input values and a controller to
break."""

from __future__ import annotations

import numpy as np

import obdsmc
from numerics import random_loop, user_shapes


def law_case(rng, m, p, ts, n=3, steps=60):
    """A random loop for the law tests: ``(A, B, C, G, H)`` of :func:`random_loop` with the LQ surface of
    ``Q = I``, its ``Model`` of sampling period ``ts``, a desired trajectory ``xd`` of the model driven by random
    inputs, and random ``x0``, ``xh0``."""
    A, B, C, _, H = random_loop(rng, n, m, p)
    G = np.atleast_2d(obdsmc.lqsmc(A, B, np.eye(n)))
    b, c = user_shapes(B, C)
    model = obdsmc.Model(A, b, c, ts)
    xd = np.zeros((steps + 1, n))
    xd[0] = 0.5 * rng.standard_normal(n)
    for k in range(steps):
        xd[k + 1] = A @ xd[k] + B @ (0.2 * rng.standard_normal(m))
    x0, xh0 = rng.standard_normal(n), rng.standard_normal(n)
    return (A, B, C, G, H), model, xd, x0, xh0


def one(x, m):
    """A per-input value as a Controller takes it: a number for one input."""
    x = np.asarray(x, float)
    return float(x[0]) if m == 1 else x


def effect_on_s(A, B, C, G, H, x0, xh0, w, steps):
    """``delta(k) = -G H C e(k)``, the disturbance's effect on ``s`` on the exact model without delays, from the
    estimation error ``e(k+1) = (A - H C) e(k) + B w(k)``, ``e(0) = x0 - xh0`` (independent of the law)."""
    e = np.asarray(x0, float) - xh0
    out = []
    for k in range(steps):
        out.append(-G @ H @ C @ e)
        e = (A - H @ C) @ e + B @ w[k]
    return np.array(out)


def double_integrator(ts):
    """``x = (position, velocity)`` sampled at ``ts``, both states measured, a deadbeat observer ``H = A``
    (so ``xh(k) = x(k) - B w(k-1)`` and ``delta(k) = -G A B w(k-1)``)."""
    A = np.array([[1.0, ts], [0.0, 1.0]])
    B = np.array([0.5 * ts**2, ts])
    return obdsmc.Model(A, B, np.eye(2), ts), A


def bad(ts, **kw):
    """A two-input controller on a three-state diagonal model, with the law keywords ``kw`` (to refuse)."""
    model = obdsmc.Model(np.diag([0.9, 0.8, 0.7]), np.eye(3)[:, :2], np.eye(3), ts)
    return obdsmc.Controller(model, np.eye(3)[:2], 0.5 * np.eye(3), 0.25, 1.0, **kw)
