"""Accuracy of the surface designs against 50-digit references, canonical route vs orthogonal regular route.

    PYTHONPATH=python python3 benches/accuracy.py [--seed 1] [--per-order 4]

For each case, ``lqsmc`` is compared with the reduced Riccati problem solved in mpmath at 50 digits
(tests/mp_reference.py: mpmath QR, Newton-Hewer with Smith's doubling), as ``||G - G_ref||_F / ||G_ref||_F``;
``place_g`` by the largest relative distance between the requested poles and the eigenvalues of the sliding
motion of the double-precision ``G``, computed at 50 digits. ``cond`` is the regular route's own estimate of the
relative error divided by eps (the conditioning of the problem: see ``obdsmc.lqsmc``); ``kT`` the canonical
transform's condition number. Cases: random pairs of orders 2-10, with badly scaled states (a diagonal
similarity with entries 10^U(-3, 3)) and nearly uncontrollable ones (B within 10^-U(2, 8) of orthogonal to a
left eigenvector); the 8-mass spring chain at 10 ms (unit masses and springs, force on the first mass, ``Q = I``,
``place_g`` at the poles of the LQ sliding motion); the thesis beam (``models.flexible_beam()``, Ts = 0.02)
with diagonal weights 10^U(-1, 3). ``-`` marks a route that raised (the error class is counted).
"""

from __future__ import annotations

import argparse
import os
import sys
import warnings

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "tests"))
import mp_reference as R  # noqa: E402

import obdsmc  # noqa: E402
from obdsmc import _core  # noqa: E402

EPS = np.finfo(float).eps


def chain(N: int = 8, Ts: float = 0.01) -> tuple[np.ndarray, np.ndarray]:
    n = 2 * N
    K = np.zeros((N, N))
    for i in range(N):
        K[i, i] += 1.0
        if i + 1 < N:
            K[i, i] += 1.0
            K[i, i + 1] -= 1.0
            K[i + 1, i] -= 1.0
    Ac = np.zeros((n, n))
    Ac[:N, N:] = np.eye(N)
    Ac[N:, :N] = -K
    Bc = np.zeros((n, 1))
    Bc[N, 0] = 1.0
    return obdsmc.c2d(Ac, Bc, Ts)


def random_case(rng: np.random.Generator, n: int, m: int, kind: str) -> tuple[np.ndarray, np.ndarray]:
    A = rng.normal(size=(n, n)) / np.sqrt(n)
    B = rng.normal(size=(n, m))
    if kind == "scaled":
        d = 10.0 ** rng.uniform(-3, 3, n)
        A = A * d[None, :] / d[:, None]
        B = B / d[:, None]
    elif kind == "near-uncontrollable":
        ev, W = np.linalg.eig(A.T)
        real = np.flatnonzero(np.abs(ev.imag) < 1e-12)
        if real.size:
            w = W[:, real[0]].real
            w /= np.linalg.norm(w)
            delta = 10.0 ** -rng.uniform(2, 8)
            B = B - np.outer(w, w @ B) + delta * np.outer(w, rng.normal(size=m))
    return A, B


def rel(g: np.ndarray, ref: np.ndarray) -> float:
    return float(np.linalg.norm(np.atleast_2d(g) - ref) / np.linalg.norm(ref))


def run_case(name: str, A: np.ndarray, B: np.ndarray, Q: np.ndarray, poles: np.ndarray | None) -> list[dict]:
    n, m = B.shape
    out = []
    try:
        ref = R.lqsmc(A, B, Q, R.reduced_start(A, B, Q))
    except Exception as e:  # no reference: an ill-posed case, skipped
        return [{"case": name, "skip": f"no reference ({type(e).__name__})"}]
    row: dict = {"case": name, "design": "lqsmc", "n": n, "m": m}
    try:
        g, est = _core.lqsmc(A, B, Q, "regular")
        row["regular"], row["cond"] = rel(g, ref), est / EPS
    except obdsmc.ObdsmcError as e:
        row["regular"], row["cond"] = type(e).__name__, np.nan
    if m == 1:
        try:
            row["kT"] = obdsmc.canonical_form(A, B[:, 0]).cond
        except obdsmc.ObdsmcError:
            row["kT"] = np.inf
        try:
            row["canonical"] = rel(obdsmc.lqsmc(A, B[:, 0], Q, method="canonical"), ref)
        except obdsmc.ObdsmcError as e:
            row["canonical"] = type(e).__name__
    out.append(row)
    if poles is None:
        # The poles of the LQ sliding motion (a placement that is feasible for the plant).
        poles = np.array(R.sliding_poles(A, B, ref))
    prow: dict = {"case": name, "design": "place_g", "n": n, "m": m}
    try:
        g, est = _core.place_g(A, B, poles.astype(complex), "regular")
        prow["regular"], prow["cond"] = R.pole_error(R.sliding_poles(A, B, g), poles), est / EPS
    except obdsmc.ObdsmcError as e:
        prow["regular"], prow["cond"] = type(e).__name__, np.nan
    if m == 1:
        prow["kT"] = row.get("kT", np.nan)
        try:
            g = obdsmc.place_g(A, B[:, 0], poles, method="canonical")
            prow["canonical"] = R.pole_error(R.sliding_poles(A, B, g[None, :]), poles)
        except obdsmc.ObdsmcError as e:
            prow["canonical"] = type(e).__name__
    out.append(prow)
    return out


def fmt(x: object) -> str:
    if isinstance(x, str):
        return x
    if x is None or (isinstance(x, float) and np.isnan(x)):
        return "-"
    return f"{x:.1e}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--per-order", type=int, default=3, help="random cases per order, kind and m")
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    warnings.simplefilter("ignore", obdsmc.AccuracyWarning)
    rows: list[dict] = []
    A, B = chain()
    rows += run_case("8-mass chain, Q = I", A, B, np.eye(16), None)
    beam = obdsmc.models.flexible_beam()
    Bb = np.asarray(beam.B, dtype=float).reshape(-1, 1)
    for i in range(6):
        q = np.diag(10.0 ** rng.uniform(-1, 3, 4))
        rows += run_case(f"beam, Q = diag(10^U(-1,3)) #{i}", beam.A, Bb, q, None)
    for kind in ("scaled", "near-uncontrollable", "plain"):
        for n in range(2, 11):
            for m in (1, 2):
                if m >= n:
                    continue
                for j in range(args.per_order):
                    A, B = random_case(rng, n, m, kind)
                    poles = np.sort(rng.uniform(-0.8, 0.9, n - m))
                    if n - m >= 2:
                        poles = poles.astype(complex)
                        poles[0], poles[1] = 0.3 + 0.4j, 0.3 - 0.4j
                    rows += run_case(f"{kind} n={n} m={m} #{j}", A, B, np.eye(n), poles)
    print(f"{'case':36s} {'design':8s} {'cond':>8s} {'kT':>8s} {'canonical':>20s} {'regular':>20s}")
    for r in rows:
        if "skip" in r:
            print(f"{r['case']:36s} {r['skip']}")
            continue
        print(f"{r['case']:36s} {r['design']:8s} {fmt(r.get('cond')):>8s} {fmt(r.get('kT')):>8s} "
              f"{fmt(r.get('canonical')):>20s} {fmt(r['regular']):>20s}")
    # Summary: the worst error per decade of the problem's condition, one input (both routes) and two.
    print("\nworst relative error by the problem's condition (cond = the regular route's estimate / eps)")
    print(f"{'design':8s} {'m':>2s} {'cond':>12s} {'cases':>6s} {'canonical':>10s} {'regular':>10s} "
          f"{'reg 10x better':>14s} {'can 10x better':>14s} {'err/est max':>11s} {'raised c/r':>10s}")
    for design in ("lqsmc", "place_g"):
        for m in (1, 2):
            sel = [r for r in rows if r.get("design") == design and r.get("m") == m]
            for lo in range(0, 18, 3):
                bucket = [r for r in sel if isinstance(r.get("cond"), float)
                          and 10**lo <= max(r["cond"], 1) < 10 ** (lo + 3)]
                if not bucket:
                    continue
                can = [r["canonical"] for r in bucket if isinstance(r.get("canonical"), float)]
                reg = [r["regular"] for r in bucket if isinstance(r.get("regular"), float)]
                both = [(r["canonical"], r["regular"]) for r in bucket
                        if isinstance(r.get("canonical"), float) and isinstance(r.get("regular"), float)]
                rb = sum(c > 10 * max(g, 1e-16) for c, g in both)
                cb = sum(g > 10 * max(c, 1e-16) for c, g in both)
                ratio = max((r["regular"] / (r["cond"] * EPS) for r in bucket if isinstance(r.get("regular"), float)),
                            default=float("nan"))
                raised_c = sum(isinstance(r.get("canonical"), str) for r in bucket)
                raised_r = sum(isinstance(r.get("regular"), str) for r in bucket)
                print(f"{design:8s} {m:2d} {f'1e{lo}-1e{lo + 3}':>12s} {len(bucket):6d} "
                      f"{fmt(max(can) if can else None):>10s} {fmt(max(reg) if reg else None):>10s} "
                      f"{(f'{rb}' if m == 1 else '-'):>14s} {(f'{cb}' if m == 1 else '-'):>14s} {fmt(ratio):>11s} "
                      f"{(f'{raised_c}/{raised_r}' if m == 1 else f'-/{raised_r}'):>10s}")
            raised = [r for r in sel if isinstance(r.get("regular"), str)]
            if raised:
                print(f"{design:8s} {m:2d} regular route raised on {len(raised)} (no cond): "
                      + ", ".join(sorted({r["regular"] for r in raised})))

if __name__ == "__main__":
    main()
