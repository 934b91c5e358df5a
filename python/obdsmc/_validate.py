"""One place that turns user input into the arrays the Rust core takes, naming the argument at fault.

The core itself checks squareness, matching shapes, finiteness, symmetry and definiteness (so Rust users get
the same messages); this module handles what only Python sees: conversion to float64, the rank of an array
(single-input/single-output vectors may be 1-D or column/row 2-D), scalar weights, and complex poles.
"""

from __future__ import annotations

import numbers

import numpy as np

from obdsmc._core import ObdsmcError, ParameterError, ShapeError

_F64 = np.dtype(np.float64)


def _array(x, name: str) -> np.ndarray:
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
    arr = _array(x, name)
    if arr.ndim != 2:
        raise ShapeError(f"{name}: must be a 2-D array, got {arr.ndim}-D with shape {arr.shape}")
    return arr


def column(x, name: str) -> np.ndarray:
    """A single-input column vector (``B``): shape ``(n,)`` or ``(n, 1)``; returns ``(n,)``."""
    arr = _array(x, name)
    if arr.ndim == 1:
        return arr
    if arr.ndim == 2 and arr.shape[1] == 1:
        return arr[:, 0]
    raise ShapeError(
        f"{name}: must be a vector of shape (n,) or (n, 1) for a single-input system, got shape {arr.shape}"
    )


def row(x, name: str) -> np.ndarray:
    """A single-output row vector (``C``, ``G``): shape ``(n,)`` or ``(1, n)``; returns ``(n,)``."""
    arr = _array(x, name)
    if arr.ndim == 1:
        return arr
    if arr.ndim == 2 and arr.shape[0] == 1:
        return arr[0]
    raise ShapeError(f"{name}: must be a vector of shape (n,) or (1, n), got shape {arr.shape}")


def weight(x, name: str) -> np.ndarray:
    """A weight or covariance: a number (taken as 1x1) or a 2-D array."""
    arr = _array(x, name)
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
