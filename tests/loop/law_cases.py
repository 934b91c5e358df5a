"""The random loops of the switching-law tests (built with obdsmc's design and model, unlike ``numerics``)."""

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
