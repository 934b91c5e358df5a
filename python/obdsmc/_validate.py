"""One place that turns user input into the arrays the Rust core takes, naming the argument at fault.

The core itself checks squareness, matching shapes, finiteness, symmetry and definiteness (so Rust users get
the same messages); this module handles what only Python sees: conversion to float64, the rank of an array
(single-input/single-output vectors may be 1-D or column/row 2-D), scalar weights, complex poles, and the types
of seeds, delays and exogenous signals. It imports nothing of the package but ``_core``: every other module may
use it.
"""

from __future__ import annotations

import importlib
import numbers
import os
from typing import Any, cast

import numpy as np

from obdsmc import _core
from obdsmc._core import NonFiniteError, ObdsmcError, ParameterError, ShapeError

_F64 = np.dtype(np.float64)


#: The longest delay accepted, in samples (the Rust core's limit).
MAX_DELAY = _core.MAX_DELAY


def _masked_inside(x: Any) -> bool:
    """A (nested) list or tuple holds a ``numpy.ma`` array or the ``numpy.ma.masked`` constant."""
    for item in x:
        if isinstance(item, np.ma.MaskedArray) or (isinstance(item, (list, tuple)) and _masked_inside(item)):
            return True
    return False


def unmasked(x: Any, name: str) -> Any:
    """``x`` itself, or the data of a ``numpy.ma`` array none of whose entries is masked.

    A masked entry is missing data: it is refused naming the argument and the entry, never read as a number
    (``np.asarray`` would silently return the value hidden under the mask).
    """
    if isinstance(x, np.ma.MaskedArray):  # also the constant numpy.ma.masked
        mask = np.ma.getmaskarray(x)
        if mask.any():
            where = ", ".join(str(int(i)) for i in np.argwhere(mask)[0]) if mask.ndim else ""
            raise NonFiniteError(f"{name}: entry ({where}) is masked; masked entries are missing data, not "
                                 "numbers (fill them, e.g. with .filled(value), or leave them out)")
        return np.ma.getdata(x)
    if isinstance(x, (list, tuple)) and _masked_inside(x):
        raise NonFiniteError(f"{name}: holds numpy.ma masked values; masked entries are missing data, not numbers "
                             "(fill them, e.g. with .filled(value), or leave them out)")
    return x


def array(x: Any, name: str) -> np.ndarray:
    """A float64 array of any rank (integers and booleans converted; complex and non-numeric data refused;
    masked arrays only when nothing is masked, see :func:`unmasked`)."""
    if type(x) is np.ndarray and x.dtype == _F64:
        return x
    x = unmasked(x, name)
    try:
        arr = np.asarray(x)
    except Exception as exc:  # ragged lists and the like
        raise ShapeError(f"{name}: cannot be read as an array ({exc})") from None
    if arr.dtype.kind == "c":
        raise ObdsmcError(f"{name}: must be real, got a complex array")
    if arr.dtype.kind not in "biuf":
        raise ShapeError(f"{name}: must hold real numbers, got an array of dtype {arr.dtype}")
    return arr.astype(_F64, copy=False)


def matrix(x: Any, name: str) -> np.ndarray:
    """A 2-D float64 array."""
    arr = array(x, name)
    if arr.ndim != 2:
        raise ShapeError(f"{name}: must be a 2-D array, got {arr.ndim}-D with shape {arr.shape}")
    return arr


def column(x: Any, name: str) -> np.ndarray:
    """A single-input column vector (``B``): shape ``(n,)`` or ``(n, 1)``; returns ``(n,)``."""
    arr = array(x, name)
    if arr.ndim == 1:
        return arr
    if arr.ndim == 2 and arr.shape[1] == 1:
        return arr[:, 0]
    raise ShapeError(
        f"{name}: must be a vector of shape (n,) or (n, 1) for a single-input system, got shape {arr.shape}"
    )


def row(x: Any, name: str) -> np.ndarray:
    """A single-output row vector (``C``, ``G``): shape ``(n,)`` or ``(1, n)``; returns ``(n,)``."""
    arr = array(x, name)
    if arr.ndim == 1:
        return arr
    if arr.ndim == 2 and arr.shape[0] == 1:
        return cast(np.ndarray, arr[0])
    raise ShapeError(f"{name}: must be a vector of shape (n,) or (1, n), got shape {arr.shape}")


def columns(x: Any, name: str) -> np.ndarray:
    """An input matrix (``B``) of ``m >= 1`` columns: shape ``(n,)`` (one input) or ``(n, m)``; returns
    ``(n, m)``."""
    arr = array(x, name)
    return matrix(arr.reshape(-1, 1) if arr.ndim == 1 else arr, name)


def rows(x: Any, name: str) -> np.ndarray:
    """An output matrix or surface (``C``, ``G``) of ``p >= 1`` rows: shape ``(n,)`` (one row) or ``(p, n)``;
    returns ``(p, n)``."""
    arr = array(x, name)
    return matrix(arr.reshape(1, -1) if arr.ndim == 1 else arr, name)


def weight(x: Any, name: str) -> np.ndarray:
    """A weight or covariance: a number (taken as 1x1) or a 2-D array."""
    arr = array(x, name)
    if arr.ndim == 0:
        return arr.reshape(1, 1)
    if arr.ndim != 2:
        raise ShapeError(f"{name}: must be a number or a 2-D array, got shape {arr.shape}")
    return arr


def poles(x: Any, name: str = "poles") -> np.ndarray:
    """Desired eigenvalues as a 1-D complex128 array (real lists are fine)."""
    x = unmasked(x, name)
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


def real(x: Any, name: str) -> float:
    """A real number (a Python or NumPy number, or an array of one entry; not a bool), finite or not."""
    x = unmasked(x, name)
    if isinstance(x, np.ndarray) and x.size == 1:
        x = x.reshape(()).item()
    if isinstance(x, bool) or not isinstance(x, numbers.Real):
        raise ParameterError(f"{name}: must be a real number, got {x!r}")
    return float(x)


def scalar(x: Any, name: str) -> float:
    """A finite real number."""
    v = real(x, name)
    if not np.isfinite(v):
        raise ParameterError(f"{name}: must be finite, got {v}")
    return v


def finite(arr: np.ndarray, name: str) -> np.ndarray:
    """``arr`` when every entry is finite; else a ``NonFiniteError`` naming the first bad entry by its index
    (``entry 3`` of a vector, ``entry (1, 2)`` of a matrix) and value."""
    bad = np.flatnonzero(~np.isfinite(arr))
    if bad.size:
        idx = tuple(int(i) for i in np.unravel_index(int(bad[0]), arr.shape))
        where = str(idx[0]) if len(idx) == 1 else "(" + ", ".join(map(str, idx)) + ")"
        raise NonFiniteError(f"{name}: entry {where} is {arr[idx]}; all entries must be finite")
    return arr


def vector(x: Any, name: str, n: int) -> np.ndarray:
    """A finite, C-contiguous float64 vector of length ``n`` from a 1-D array or a row/column 2-D one."""
    arr = array(x, name)
    if arr.ndim == 2 and 1 in arr.shape:
        arr = arr.reshape(-1)
    if arr.ndim != 1 or arr.shape[0] != n:
        raise ShapeError(f"{name}: must be a vector of length {n}, got shape {np.shape(x)}")
    finite(arr.reshape(-1, 1), name)  # named as the column it is
    return np.ascontiguousarray(arr)


def whole(x: Any) -> bool:
    """``x`` is a Python or NumPy integer (not a bool)."""
    return not isinstance(x, bool) and isinstance(x, (int, np.integer))


def seed(x: Any, name: str = "seed") -> int:
    """A seed of the core's noise generator: an integer in ``[0, 2**64)``."""
    if not whole(x) or not 0 <= x < 2**64:
        raise ParameterError(f"{name}: must be an integer in [0, 2**64), got {x!r}")
    return int(x)


def delay(x: Any, name: str) -> int:
    """A delay in samples: a non-negative integer, at most :data:`MAX_DELAY` (so that it fits the core's
    unsigned integers; the core checks the same limit)."""
    if not whole(x) or x < 0:
        raise ParameterError(f"{name}: must be a non-negative whole number of samples, got {x!r}")
    if x > MAX_DELAY:
        raise ParameterError(f"{name}: must be at most {MAX_DELAY} samples, got {x}")
    return int(x)


#: The largest delay :func:`obdsmc.with_input_delay`, :func:`obdsmc.delayed_xd` and :func:`obdsmc.input_delay_design`
#: accept: the loop matrix's limit (:func:`obdsmc.loop_matrix` builds loops up to 2000 samples of delay). The
#: augmented model is dense, of order ``n + d``, and a design on it costs about ``(n + d)^3`` (a few seconds at
#: ``d = 400``).
MAX_AUGMENTED_DELAY = 2000


def augmented_delay(x: Any, name: str = "delay") -> int:
    """A delay the augmented model of :func:`obdsmc.with_input_delay` can hold: at most
    :data:`MAX_AUGMENTED_DELAY` samples."""
    dl = delay(x, name)
    if dl > MAX_AUGMENTED_DELAY:
        raise ParameterError(f"{name}: the augmented model holds at most {MAX_AUGMENTED_DELAY} samples of delay "
                             f"(order n + d, dense), got {dl}")
    return dl


def signal(x: Any, name: str, steps: int | None,
           channels: int = 1) -> tuple[np.ndarray | None, float | None]:
    """An exogenous signal: ``None``, a number (a white-noise standard deviation, every channel) or one value per
    sample: shape ``(N,)`` for one channel, ``(N, channels)`` for several.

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
    if channels > 1:
        if arr.ndim != 2 or arr.shape != (steps, channels):
            raise ShapeError(f"{name}: must have one row of {channels} values (one per channel) per sample, shape "
                             f"({steps}, {channels}), got shape {arr.shape}")
        return arr, None
    if arr.ndim != 1 or arr.shape[0] != steps:
        raise ShapeError(f"{name}: must have one value per sample ({steps}), got shape {arr.shape}")
    return arr, None


def per_input(x: Any, name: str, m: int) -> float | np.ndarray:
    """A per-input parameter (``K``, ``phi``, ``u_max``): a number (every input) or a vector of ``m`` values;
    one value is returned as a float (``m = 1``)."""
    if np.ndim(x) == 0 or (m == 1 and np.size(x) == 1):
        return scalar(x, name)
    arr = array(x, name)
    if arr.ndim != 1 or arr.shape[0] != m:
        raise ShapeError(f"{name}: must be a number or have one value per input (m = {m}), got shape "
                         f"{np.shape(x)}")
    if not np.all(np.isfinite(arr)):
        i = int(np.flatnonzero(~np.isfinite(arr))[0])
        raise ParameterError(f"{name}[{i}]: must be finite, got {arr[i]}")
    return np.ascontiguousarray(arr)



# ---------------------------------------------------------------------------------------------------------------
# The domains of the law (3.3): one check for every entry point, in the core's words.


def _core_float(x: float) -> str:
    """``x`` as the core's messages print an ``f64`` (Rust's ``{}``: shortest round-trip digits, positional)."""
    if np.isnan(x):
        return "NaN"
    if np.isinf(x):
        return "inf" if x > 0 else "-inf"
    return np.format_float_positional(x, unique=True, trim="-")


def _core_exp(x: float) -> str:
    """``x`` as Rust's ``{:e}`` prints it (shortest round-trip digits, exponent without ``+``)."""
    return np.format_float_scientific(x, unique=True, trim="-", exp_digits=1).replace("e+", "e")


def sliding_gain(x: Any, name: str = "K") -> float:
    """A sliding gain ``K >= 0``, finite: the check of the core's ``validate::sliding_gain``, word for word."""
    k = real(x, name)
    if not (np.isfinite(k) and k >= 0.0):
        raise ParameterError(f"{name}: the sliding gain must be non-negative and finite, got {_core_float(k)}")
    return k


def boundary_layer(x: Any, name: str = "phi") -> float:
    """A boundary-layer thickness ``phi > 0``, finite, whose reciprocal is finite (the law multiplies by
    ``1/phi``): the check of the core's ``validate::boundary_layer``, word for word."""
    phi = real(x, name)
    if not (np.isfinite(phi) and phi > 0.0):
        raise ParameterError(f"{name}: the boundary-layer thickness must be positive, got {_core_float(phi)}")
    with np.errstate(over="ignore", divide="ignore"):
        if not np.isfinite(1.0 / phi):
            raise ParameterError(f"{name}: the boundary-layer thickness {_core_exp(phi)} is too small: its "
                                 "reciprocal overflows")
    return phi


def gains(K: Any, phi: Any, k_name: str = "K", phi_name: str = "phi") -> tuple[float, float, float]:
    """``(K, phi, gamma)`` with ``gamma = 1 - K/phi`` (Theorem 1's eigenvalue), each checked: ``K`` by
    :func:`sliding_gain`, ``phi`` by :func:`boundary_layer`, and ``gamma`` finite (``K/phi`` overflowing is bad
    scaling, refused rather than carried as ``-inf``)."""
    k, phi = sliding_gain(K, k_name), boundary_layer(phi, phi_name)
    with np.errstate(over="ignore"):
        gamma = 1.0 - k / phi
    if not np.isfinite(gamma):
        raise ParameterError(f"{k_name}: K / phi = {k:g} / {phi:g} overflows, so gamma = 1 - K/phi is not finite; "
                             "the gains are badly scaled")
    return k, phi, gamma


# ---------------------------------------------------------------------------------------------------------------
# Memory: work whose result must be held is estimated before it is allocated.

_GIB = 2.0**30


def _physical_memory() -> int | None:
    try:
        return int(os.sysconf("SC_PAGE_SIZE")) * int(os.sysconf("SC_PHYS_PAGES"))
    except (AttributeError, ValueError, OSError):  # not POSIX, or not reported
        return None


#: The most memory one call may allocate for its results, in bytes: half of this machine's physical memory
#: (16 GiB where the operating system does not report it). A call over it is refused before allocating.
MEMORY_LIMIT = (_physical_memory() or 2 * 16 * 2**30) // 2


def allocation(nbytes: float, name: str, what: str) -> None:
    """Refuse, naming the argument ``name``, work whose results (``what``) need more than :data:`MEMORY_LIMIT`
    bytes. ``nbytes`` may be a Python integer of any size."""
    if nbytes > MEMORY_LIMIT:
        size = nbytes / _GIB
        text = f"{size:,.1f} GiB" if size < 1e6 else f"{size:.3g} GiB"
        raise ParameterError(f"{name}: {what} would need about {text}, more than the limit of "
                             f"{MEMORY_LIMIT / _GIB:,.1f} GiB (half of this machine's physical memory)")


def surface_scale(G: np.ndarray, B: np.ndarray, name: str = "G") -> None:
    """``G B`` and ``‖G‖ ‖B‖`` finite: the test ``|G B| > tol ‖G‖ ‖B‖`` that refuses a zero ``G B`` would
    otherwise call an overflowing surface "zero". Refused as bad scaling, naming ``name``."""
    with np.errstate(over="ignore", invalid="ignore"):
        gb = float(np.dot(G, B))
        scale = float(np.linalg.norm(G)) * float(np.linalg.norm(B))
    if not (np.isfinite(gb) and np.isfinite(scale)):
        raise _core.NumericalError(f"{name}: G B = {gb:g} with ‖G‖ ‖B‖ = {scale:g} overflows; the surface (or B) is "
                                   "badly scaled: rescale G")


def optional(module: str, feature: str) -> Any:
    """The optional dependency ``module`` (imported only when ``feature`` is used), or an ``ImportError`` saying
    which feature needs it and how to install it."""
    try:
        return importlib.import_module(module)
    except ImportError:
        raise ImportError(f"{feature} needs {module} (pip install {module})") from None
