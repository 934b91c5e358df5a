"""What the analysis tests share: seeded random models and controllers (real poles kept apart), a check that a
refusal is an obdsmc error naming its argument, and a plant broken after construction to reach the loop code's
own checks."""

from __future__ import annotations

import numpy as np
import pytest

import obdsmc


def distinct_real(rng, k, radius):
    """``k`` real poles in ``(-radius, radius)``, at least ``radius / (2k)`` apart."""
    if k == 0:
        return np.zeros(0)
    base = np.linspace(-radius, radius, k + 2)[1:-1]
    return base + rng.uniform(-0.2, 0.2, k) * (2 * radius / (k + 2))


def random_model(rng, n, Ts=0.1):
    return obdsmc.Model(rng.standard_normal((n, n)) / np.sqrt(n), rng.standard_normal(n), rng.standard_normal(n),
                        Ts)


def random_controller(rng, n, *, surface_radius=0.6, observer_poles=None, gamma=0.75, model=None):
    m = random_model(rng, n) if model is None else model
    G = [1.0] if n == 1 else obdsmc.place_g(m.A, m.B, distinct_real(rng, n - 1, surface_radius))
    if observer_poles is None:
        observer_poles = distinct_real(rng, n, 0.6)
    H = obdsmc.observer_gain(m.A, m.C, observer_poles)
    return obdsmc.Controller(m, G, H, 1.0 - gamma, 1.0)


def raises_naming(exc, arg, fn, *a, **kw):
    with pytest.raises(exc) as info:
        fn(*a, **kw)
    assert isinstance(info.value, obdsmc.ObdsmcError)
    assert arg in str(info.value), str(info.value)
    return info.value


def broken_plant(model, attr, value):
    """A Model validates its own shapes on construction; break one afterwards to reach the loop code's checks."""
    p = obdsmc.Model(model.A, model.B, model.C, model.Ts)
    setattr(p, attr, value)
    return p
