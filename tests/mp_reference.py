"""High-precision references for the surface designs (tests and benches/accuracy.py only), in mpmath.

Independent of obdsmc's arithmetic: the orthogonal transform is mpmath's QR of ``B``, the reduced Riccati
equation is solved by Newton-Hewer iteration (each Stein equation by Smith's doubling) at ``DPS`` digits, started
from any stabilising gain (Newton's fixed point is the exact solution whatever the start).

Also the seeded accuracy collection of benches/accuracy.py and tests/design/test_accuracy_collection.py:
:func:`collection` (plain, graded and nearly uncontrollable systems of orders 2-8), :func:`measure` (the error of
each design route against these references) and the counts' predicates :func:`worse` and :func:`silent`.
"""

from __future__ import annotations

import mpmath as mp
import numpy as np

DPS = 50


def _m(x: np.ndarray) -> mp.matrix:
    x = np.atleast_2d(np.asarray(x, dtype=float))
    return mp.matrix([[mp.mpf(float(v)) for v in row] for row in x])


def _np(x: mp.matrix) -> np.ndarray:
    return np.array([[float(x[i, j]) for j in range(x.cols)] for i in range(x.rows)])


def _stein(F: mp.matrix, M: mp.matrix) -> mp.matrix:
    """``X = F' X F + M`` by Smith's doubling (``rho(F) < 1``)."""
    X, Fk = M.copy(), F.copy()
    for _ in range(200):
        step = Fk.T * X * Fk
        X = X + step
        Fk = Fk * Fk
        if mp.mnorm(step, 1) <= mp.mpf(10) ** (-DPS + 5) * mp.mnorm(X, 1) or mp.mnorm(Fk, 1) < mp.mpf(10) ** (-3 * DPS):
            return X
    raise RuntimeError("Smith's doubling did not converge (closed loop not stable?)")


def regular_transform(B: np.ndarray) -> mp.matrix:
    """An orthogonal ``T`` with ``T B = [0; B2]`` at ``DPS`` digits (mpmath QR, the first ``m`` rows moved last)."""
    n, m = B.shape
    Q, _ = mp.qr(_m(B), mode="full")
    Qt = Q.T
    T = mp.matrix(n, n)
    for i in range(n):
        for j in range(n):
            T[i, j] = Qt[(i + m) % n, j]
    return T


def lqsmc(A: np.ndarray, B: np.ndarray, Q: np.ndarray, K0: np.ndarray) -> np.ndarray:
    """The LQ-optimal surface ``G`` (``m x n``, ``G B = I``) at ``DPS`` digits; ``K0`` a stabilising gain of the
    reduced problem (any, e.g. from a double-precision design: only the start of Newton's iteration)."""
    with mp.workdps(DPS):
        n, m = B.shape
        k = n - m
        T = regular_transform(B)
        Az = T * _m(A) * T.T
        Qz = T * _m(Q) * T.T
        Bz = T * _m(B)
        A11, A12 = Az[0:k, 0:k], Az[0:k, k:n]
        Q11, Q12, Q22 = Qz[0:k, 0:k], Qz[0:k, k:n], Qz[k:n, k:n]
        L = mp.inverse(Q22) * Q12.T
        Ah, Qh = A11 - A12 * L, Q11 - Q12 * L
        Kg = _m(K0)
        prev = mp.inf
        for _ in range(60):
            F = Ah - A12 * Kg
            P = _stein(F, Qh + Kg.T * Q22 * Kg)
            Kn = mp.inverse(Q22 + A12.T * P * A12) * (A12.T * P * Ah)
            d = mp.mnorm(Kn - Kg, 1) / (1 + mp.mnorm(Kn, 1))
            Kg = Kn
            # Converged, or (on an ill-conditioned problem) stalled at the accuracy the working precision allows,
            # still far below double precision: Newton's steps then stop shrinking quadratically.
            if d <= mp.mpf(10) ** (-DPS + 8) or (d <= mp.mpf(10) ** -30 and d > prev / 10):
                break
            prev = d
        M = Kg + L
        S = mp.matrix(m, n)
        for i in range(m):
            for j in range(k):
                S[i, j] = M[i, j]
            S[i, k + i] = 1
        B2 = Bz[k:n, 0:m]
        G = mp.inverse(B2) * S * T
        return _np(G)


def reduced_start(A: np.ndarray, B: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """A stabilising start for :func:`lqsmc`: the gain of the reduced problem by SciPy in double precision."""
    from scipy import linalg

    n, m = B.shape
    k = n - m
    T = _np(regular_transform(B))
    Az, Qz = T @ A @ T.T, T @ Q @ T.T
    A11, A12 = Az[:k, :k], Az[:k, k:]
    Q11, Q12, Q22 = Qz[:k, :k], Qz[:k, k:], Qz[k:, k:]
    L = np.linalg.solve(Q22, Q12.T)
    Ah, Qh = A11 - A12 @ L, Q11 - Q12 @ L
    P = linalg.solve_discrete_are(Ah, A12, (Qh + Qh.T) / 2, Q22)
    return np.linalg.solve(Q22 + A12.T @ P @ A12, A12.T @ P @ Ah)


def sliding_poles(A: np.ndarray, B: np.ndarray, G: np.ndarray) -> list[complex]:
    """The ``n - m`` eigenvalues of the sliding motion of a double-precision ``G`` (``m x n``), computed at ``DPS``
    digits: ``eig(A11 - A12 M)`` with ``M = S2^-1 S1`` for ``S = G T'`` on the regular form."""
    with mp.workdps(DPS):
        n, m = B.shape
        k = n - m
        T = regular_transform(B)
        Az = T * _m(A) * T.T
        S = _m(G) * T.T
        M = mp.inverse(S[0:m, k:n]) * S[0:m, 0:k]
        if k == 0:
            return []
        E = mp.eig(Az[0:k, 0:k] - Az[0:k, k:n] * M, left=False, right=False)
        while isinstance(E, (tuple, list)) and len(E) and isinstance(E[0], (tuple, list)):
            E = E[0]
        return [complex(z) for z in E]


def pole_error(placed: list[complex], poles: np.ndarray) -> float:
    """Largest relative distance ``|z - p| / max(1, |p|)`` under a greedy pairing."""
    rest = list(placed)
    worst = 0.0
    for p in sorted(np.asarray(poles, dtype=complex), key=lambda z: (z.real, z.imag)):
        i = int(np.argmin([abs(z - p) for z in rest]))
        worst = max(worst, abs(rest.pop(i) - p) / max(1.0, abs(p)))
    return worst


# --- A seeded accuracy collection: systems, references and the error of each design route ---------------------------

#: The kinds of system in the collection.
KINDS = ("plain", "graded", "near-uncontrollable")
#: Relative error above which a design keeps fewer than about 6 digits (``obdsmc.design.ACCURACY_LIMIT``).
SIX_DIGITS = 1e-6


def collection_system(seed: int, n: int, m: int, kind: str, j: int = 0) -> dict:
    """One seeded system of the collection: ``A`` (``n x n``), ``B`` (``n x m``), the ``n - m`` poles asked of
    ``place_g`` and the weight ``Q`` of ``lqsmc``, drawn from a generator seeded by ``(seed, n, m, kind, j)``.

    ``plain``: ``A`` with N(0, 1/n) entries, ``B`` with N(0, 1) entries. ``graded``: the same pair in graded state
    coordinates, ``D^-1 A D`` and ``D^-1 B`` with ``D = diag(10^u)``, ``u`` uniform on ``[-2, 2]`` (four decades).
    ``near-uncontrollable``: ``B`` within ``delta = 10^-U(3, 7)`` of orthogonal to the left eigenvector of one
    real mode (the pair keeps that mode, but only just). Poles: uniform on ``[-0.8, 0.9]`` with one complex pair
    ``0.3 +- 0.4j`` when ``n - m >= 2``; ``Q = diag(10^U(-1, 1))``.
    """
    rng = np.random.default_rng([seed, n, m, KINDS.index(kind), j])
    A = rng.normal(size=(n, n)) / np.sqrt(n)
    B = rng.normal(size=(n, m))
    kappa = np.nan
    if kind == "graded":
        d = 10.0 ** rng.uniform(-2, 2, n)
        A = A * d[None, :] / d[:, None]
        B = B / d[:, None]
    elif kind == "near-uncontrollable":
        ev, W = np.linalg.eig(A.T)
        real = np.flatnonzero(np.abs(ev.imag) < 1e-12)
        if real.size == 0:  # no real mode: make one
            A[0, :] = 0.0
            A[0, 0] = 0.5
            ev, W = np.linalg.eig(A.T)
            real = np.flatnonzero(np.abs(ev.imag) < 1e-12)
        w = W[:, real[0]].real
        w /= np.linalg.norm(w)
        kappa = 10.0 ** -rng.uniform(3, 7)
        B = B - np.outer(w, w @ B) + kappa * np.outer(w, rng.normal(size=m))
    poles = np.sort(rng.uniform(-0.8, 0.9, n - m)).astype(complex)
    if n - m >= 2:
        poles[0], poles[1] = 0.3 + 0.4j, 0.3 - 0.4j
    Q = np.diag(10.0 ** rng.uniform(-1, 1, n))
    return {"seed": seed, "n": n, "m": m, "kind": kind, "j": j, "A": A, "B": B, "poles": poles, "Q": Q,
            "delta": kappa}


def collection(seeds: list[int], per: int, orders: range = range(2, 9), inputs: tuple[int, ...] = (1,),
               kinds: tuple[str, ...] = KINDS) -> list[dict]:
    """``per`` systems for every seed, order, number of inputs (``m < n``) and kind."""
    return [collection_system(s, n, m, k, j) for s in seeds for n in orders for m in inputs if m < n
            for k in kinds for j in range(per)]


def _route(design: str, case: dict, method: str):
    """``(G as (m, n), warned, error class name or None)`` of one design by one route."""
    import warnings

    import obdsmc

    A, B = case["A"], case["B"]
    b = B[:, 0] if B.shape[1] == 1 else B
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always", obdsmc.AccuracyWarning)
        try:
            if design == "place_g":
                g = obdsmc.place_g(A, b, case["poles"], method=method)
            else:
                g = obdsmc.lqsmc(A, b, case["Q"], method=method)
        except obdsmc.ObdsmcError as e:
            return None, False, type(e).__name__
    warned = any(issubclass(x.category, obdsmc.AccuracyWarning) for x in w)
    return np.atleast_2d(np.asarray(g, dtype=float)), warned, None


def case_key(case: dict) -> tuple:
    """The identity of a collection system (its seed, order, inputs, kind and index)."""
    return (case["seed"], case["n"], case["m"], case["kind"], case["j"])


def measure(case: dict, designs: tuple[str, ...] = ("place_g", "lqsmc"), refs: dict | None = None) -> list[dict]:
    """The error of every route (``regular``, ``auto``; ``canonical`` for one input) of each design against
    references at ``DPS`` digits: ``place_g`` by :func:`pole_error` of the sliding motion of ``G`` (computed at
    ``DPS`` digits) from the poles asked; ``lqsmc`` by ``||G - G_ref||_F / ||G_ref||_F`` with ``G_ref`` from
    :func:`lqsmc`. A row per design: ``err[route]`` (``None`` where the route raised, its class in
    ``raised[route]``), ``warned[route]``; ``ref`` is ``None`` when no reference exists (``lqsmc`` whose reduced
    problem SciPy cannot start). ``refs`` caches the ``lqsmc`` references by :func:`case_key` (they do not depend
    on the code measured)."""
    A, B = case["A"], case["B"]
    m = B.shape[1]
    routes = ("regular", "canonical", "auto") if m == 1 else ("regular", "auto")
    rows = []
    for design in designs:
        row = {k: case[k] for k in ("seed", "n", "m", "kind", "j")}
        row.update(design=design, err={}, warned={}, raised={}, ref=True)
        ref = None
        if design == "lqsmc":
            key = case_key(case)
            if refs is not None and key in refs:
                ref = refs[key]
            else:
                try:
                    ref = lqsmc(A, B, case["Q"], reduced_start(A, B, case["Q"]))
                except Exception:  # no stabilising start in double precision: no reference
                    ref = None
                if refs is not None:
                    refs[key] = ref
            if ref is None:
                row["ref"] = None
        seen: dict[bytes, float] = {}
        for route in routes:
            g, warned, raised = _route(design, case, route)
            row["warned"][route], row["raised"][route] = warned, raised
            if g is None or row["ref"] is None:
                row["err"][route] = None
                continue
            key = g.tobytes()
            if key not in seen:
                if design == "place_g":
                    seen[key] = pole_error(sliding_poles(A, B, g), case["poles"])
                else:
                    seen[key] = float(np.linalg.norm(g - ref) / np.linalg.norm(ref))
            row["err"][route] = seen[key]
        rows.append(row)
    return rows


def worse(row: dict, route: str, than: str, factor: float = 10.0, good: float = 1e-8) -> bool:
    """``route`` more than ``factor`` times worse than ``than`` where ``than`` is below ``good`` (a route that raised
    counts as infinitely worse; errors are floored at 1e-16)."""
    e, t = row["err"].get(route), row["err"].get(than)
    if t is None or not t < good:
        return False
    if e is None:
        return row["raised"].get(route) is not None
    return e > factor * max(t, 1e-16)


def silent(row: dict, route: str, limit: float = SIX_DIGITS) -> bool:
    """``route`` returned a result that keeps fewer than about 6 digits without an ``AccuracyWarning``."""
    e = row["err"].get(route)
    return e is not None and e > limit and not row["warned"].get(route)
