"""One place that turns user input into the arrays the Rust core takes, naming the argument at fault.

The core itself checks squareness, matching shapes, finiteness, symmetry and definiteness (so Rust users get
the same messages); this module handles what only Python sees: conversion to float64, the rank of an array
(single-input/single-output vectors may be 1-D or column/row 2-D), scalar weights, complex poles, and the types
of seeds, delays and exogenous signals. It imports nothing of the package but ``_core``: every other module may
use it.
"""

from __future__ import annotations

import numbers

import numpy as np

from obdsmc import _core
from obdsmc._core import NonFiniteError, ObdsmcError, ParameterError, ShapeError

_F64 = np.dtype(np.float64)


#: The longest delay accepted, in samples (the Rust core's limit). Today's extension does not export it.
MAX_DELAY = _core.MAX_DELAY


def array(x, name: str) -> np.ndarray:
    """A float64 array of any rank (integers and booleans converted; complex and non-numeric data refused)."""
    if type(x) is np.ndarray and x.dtype == _F64:
        return x
    try:
        arr = np.asarray(x)
    except Exception as exc:  # ragged lists and the like
        raise ShapeError(f"{name}: cannot be read as an array ({exc})") from None
    if arr.dtype.kind == "c":
        raise ObdsmcError(f"{name}: must be real, got a complex array")
    if arr.dtype.kind not in "biuf":
        raise ShapeError(f"{name}: must hold real numbers, got an array of dtype {arr.dtype}")
    return arr.astype(_F64, copy=False)


def matrix(x, name: str) -> np.ndarray:
    """A 2-D float64 array."""
    arr = array(x, name)
    if arr.ndim != 2:
        raise ShapeError(f"{name}: must be a 2-D array, got {arr.ndim}-D with shape {arr.shape}")
    return arr


def column(x, name: str) -> np.ndarray:
    """A single-input column vector (``B``): shape ``(n,)`` or ``(n, 1)``; returns ``(n,)``."""
    arr = array(x, name)
    if arr.ndim == 1:
        return arr
    if arr.ndim == 2 and arr.shape[1] == 1:
        return arr[:, 0]
    raise ShapeError(
        f"{name}: must be a vector of shape (n,) or (n, 1) for a single-input system, got shape {arr.shape}"
    )


def row(x, name: str) -> np.ndarray:
    """A single-output row vector (``C``, ``G``): shape ``(n,)`` or ``(1, n)``; returns ``(n,)``."""
    arr = array(x, name)
    if arr.ndim == 1:
        return arr
    if arr.ndim == 2 and arr.shape[0] == 1:
        return arr[0]
    raise ShapeError(f"{name}: must be a vector of shape (n,) or (1, n), got shape {arr.shape}")


def weight(x, name: str) -> np.ndarray:
    """A weight or covariance: a number (taken as 1x1) or a 2-D array."""
    arr = array(x, name)
    if arr.ndim == 0:
        return arr.reshape(1, 1)
    if arr.ndim != 2:
        raise ShapeError(f"{name}: must be a number or a 2-D array, got shape {arr.shape}")
    return arr


def poles(x, name: str = "poles") -> np.ndarray:
    """Desired eigenvalues as a 1-D complex128 array (real lists are fine)."""
    try:
        arr = np.asarray(x)
    except Exception as exc:
        raise ShapeError(f"{name}: cannot be read as an array ({exc})") from None
    if arr.ndim == 0:
        arr = arr.reshape(1)
    if arr.ndim != 1:
        raise ShapeError(f"{name}: must be a 1-D list of eigenvalues, got shape {arr.shape}")
    if arr.dtype.kind not in "biufc":
        raise ShapeError(f"{name}: must hold numbers, got dtype {arr.dtype}")
    return arr.astype(np.complex128, copy=False)


def scalar(x, name: str) -> float:
    """A finite real number."""
    if isinstance(x, np.ndarray) and x.size == 1:
        x = x.reshape(()).item()
    if isinstance(x, bool) or not isinstance(x, numbers.Real):
        raise ParameterError(f"{name}: must be a real number, got {x!r}")
    v = float(x)
    if not np.isfinite(v):
        raise ParameterError(f"{name}: must be finite, got {v}")
    return v


def vector(x, name: str, n: int) -> np.ndarray:
    """A finite, C-contiguous float64 vector of length ``n`` from a 1-D array or a row/column 2-D one."""
    arr = array(x, name)
    if arr.ndim == 2 and 1 in arr.shape:
        arr = arr.reshape(-1)
    if arr.ndim != 1 or arr.shape[0] != n:
        raise ShapeError(f"{name}: must be a vector of length {n}, got shape {np.shape(x)}")
    if not np.all(np.isfinite(arr)):
        i = int(np.flatnonzero(~np.isfinite(arr))[0])
        raise NonFiniteError(f"{name}: entry ({i}, 0) is {arr[i]}; all entries must be finite")
    return np.ascontiguousarray(arr)


def whole(x) -> bool:
    """``x`` is a Python or NumPy integer (not a bool)."""
    return not isinstance(x, bool) and isinstance(x, (int, np.integer))


def seed(x, name: str = "seed") -> int:
    """A seed of the core's noise generator: an integer in ``[0, 2**64)``."""
    if not whole(x) or not 0 <= x < 2**64:
        raise ParameterError(f"{name}: must be an integer in [0, 2**64), got {x!r}")
    return int(x)


def delay(x, name: str) -> int:
    """A delay in samples: a non-negative integer, at most :data:`MAX_DELAY` (so that it fits the core's
    unsigned integers; the core checks the same limit)."""
    if not whole(x) or x < 0:
        raise ParameterError(f"{name}: must be a non-negative whole number of samples, got {x!r}")
    if x > MAX_DELAY:
        raise ParameterError(f"{name}: must be at most {MAX_DELAY} samples, got {x}")
    return int(x)


def signal(x, name: str, steps: int):
    """An exogenous signal: ``None``, a number (a white-noise standard deviation) or one value per sample.

    Returns ``(samples, std)``, at most one of them not ``None``.
    """
    if x is None:
        return None, None
    if np.ndim(x) == 0:
        std = scalar(x, name)
        if std < 0:
            raise ParameterError(f"{name}: a noise level must be non-negative, got {std}")
        return None, std
    arr = np.ascontiguousarray(array(x, name))
    if arr.ndim != 1 or arr.shape[0] != steps:
        raise ShapeError(f"{name}: must have one value per sample ({steps}), got shape {arr.shape}")
    return arr, None

