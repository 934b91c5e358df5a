"""The bottom layer: a discrete single-input/single-output system, and its coercion.

``Model`` is the plant the thesis designs on (Chapter 3) and simulates (Chapter 4); every other module of the
package takes one, so this module imports nothing of the package but :mod:`obdsmc._core` and
:mod:`obdsmc._validate`. It is re-exported as ``obdsmc.Model`` and ``obdsmc.control.Model``.
"""

from __future__ import annotations

import numpy as np

from obdsmc import _validate as v
from obdsmc._core import NonFiniteError, ParameterError, ShapeError

__all__ = ["Model"]


class Model:
    """A discrete single-input/single-output plant ``x(k+1) = A x(k) + B u(k)``, ``y(k) = C x(k)``.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n,) or (n, 1)
    C : array_like, shape (n,) or (1, n)
    Ts : float
        Sampling period in seconds, positive.
    name : str, optional
        A label for tables and plots.

    Attributes
    ----------
    A, B, C : ndarray
        ``B`` and ``C`` 1-D.
    Ts : float
    n : int
        The order.
    Ac, Bc : ndarray or None
        The continuous-time matrices the model was discretised from, when known.

    Raises
    ------
    ShapeError, NonFiniteError, ParameterError
        Bad shapes, entries or sampling period.
    """

    def __init__(self, A, B, C, Ts, *, name: str = "", Ac=None, Bc=None):
        a = np.ascontiguousarray(v.matrix(A, "A"))
        if a.shape[0] != a.shape[1] or a.size == 0:
            raise ShapeError(f"A: must be square and non-empty, got shape {a.shape}")
        n = a.shape[0]
        if not np.all(np.isfinite(a)):
            i, j = np.argwhere(~np.isfinite(a))[0]
            raise NonFiniteError(f"A: entry ({i}, {j}) is {a[i, j]}; all entries must be finite")
        self.A = a
        self.B = v.vector(v.column(B, "B"), "B", n)
        self.C = v.vector(v.row(C, "C"), "C", n)
        if not np.any(self.B):
            raise ShapeError("B: is zero; the input reaches no state")
        ts = v.scalar(Ts, "Ts")
        if ts <= 0:
            raise ParameterError(f"Ts: the sampling period must be positive, got {ts}")
        if not isinstance(name, str):
            raise ParameterError(f"name: must be a string, got {type(name).__name__}")
        self.Ts = ts
        self.n = n
        self.name = name
        self.Ac = None if Ac is None else _continuous_matrix(Ac, n)
        self.Bc = None if Bc is None else v.vector(v.column(Bc, "Bc"), "Bc", n)

    def __repr__(self) -> str:
        return f"Model({self.name or 'unnamed'}, n={self.n}, Ts={self.Ts})"


def _continuous_matrix(Ac, n: int) -> np.ndarray:
    """``Ac``: the finite ``n x n`` continuous-time matrix a model of order ``n`` was discretised from."""
    a = np.ascontiguousarray(v.matrix(Ac, "Ac"))
    if a.shape != (n, n):
        raise ShapeError(f"Ac: must be {n} x {n} like A, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        i, j = np.argwhere(~np.isfinite(a))[0]
        raise NonFiniteError(f"Ac: entry ({i}, {j}) is {a[i, j]}; all entries must be finite")
    return a


def require_model(x, name: str = "model") -> Model:
    """``x`` itself if it is a :class:`Model`; otherwise a ``ParameterError`` naming ``name``."""
    if not isinstance(x, Model):
        raise ParameterError(f"{name}: must be an obdsmc.Model, got {type(x).__name__}")
    return x


def true_plant(model: Model, plant, name: str = "plant") -> Model:
    """The plant a loop runs on: ``plant``, or ``model`` when it is ``None``; a :class:`Model` sampled as
    ``model`` is (a loop of two systems at different rates describes no sampled loop)."""
    p = require_model(model if plant is None else plant, name)
    if not np.isclose(p.Ts, model.Ts, rtol=1e-12, atol=0):
        raise ParameterError(f"{name}: its sampling period {p.Ts} differs from the design model's {model.Ts}")
    return p
