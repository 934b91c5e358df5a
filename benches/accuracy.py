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

    PYTHONPATH=python python3 benches/accuracy.py --collection [--seeds 1 2 3 4] [--per 24] [--per-mimo 2]

The seeded collection (tests/mp_reference.py ``collection``): for every seed, order 2-8 and kind (``plain``,
``graded``: ``D^-1 A D`` with ``D`` over four decades, ``near-uncontrollable``), ``--per`` single-input systems
(4 x 7 x 3 x 24 = 2016 by default) and ``--per-mimo`` systems with m = 2 and 3; each design (``place_g`` at
its poles, ``lqsmc`` at its weight) by each route (``method="regular"``, ``"canonical"`` for one input,
``"auto"``), against 50-digit references. Printed per design, number of inputs and kind: the systems, how many
each route keeps below 1e-8, how many it raised on; where the default (``auto``) is more than 10x worse than the
better route while that route is below 1e-8; where ``regular`` is more than 10x worse than ``canonical`` below
1e-8; where both routes keep fewer than 6 digits and whether the ``AccuracyWarning`` fired; where a route keeps
fewer than 6 digits without the warning (silent).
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


def _count(rows: list[dict], pred: object) -> int:
    return sum(1 for r in rows if pred(r))  # type: ignore[operator]


def collection_report(rows: list[dict]) -> list[str]:
    """The counts of the collection, one line per design, number of inputs and kind (and their totals)."""
    out = []
    head = (f"{'design':8s} {'m':>3s} {'kind':20s} {'sys':>5s} {'noref':>5s} | {'<1e-8 reg/can/auto':>19s} | "
            f"{'raised r/c/a':>12s} | {'auto>10x':>8s} {'(>1e-8)':>7s} {'reg>10x can':>11s} {'(>1e-8)':>7s} "
            f"{'can>10x reg':>11s} | {'both<6dig':>9s} {'warned':>6s} | {'silent r/a':>10s}")
    out.append(head)
    out.append("-" * len(head))
    groups = [("m=1", lambda r: r["m"] == 1), ("m=2,3", lambda r: r["m"] > 1)]
    for design in ("place_g", "lqsmc"):
        for gname, gsel in groups:
            for kind in (*R.KINDS, "all"):
                sel = [r for r in rows if r["design"] == design and gsel(r) and (kind == "all" or r["kind"] == kind)]
                if not sel:
                    continue
                have = [r for r in sel if r["ref"] is not None]
                single = gname == "m=1"

                def good(route: str) -> int:
                    return _count(have, lambda r: (r["err"].get(route) is not None and r["err"][route] < 1e-8))

                def raised(route: str) -> int:
                    return _count(sel, lambda r: r["raised"].get(route) is not None)

                def best(r: dict) -> str:
                    e = {k: v for k, v in r["err"].items() if k != "auto" and v is not None}
                    return min(e, key=e.get) if e else "regular"

                auto_worse = _count(have, lambda r: R.worse(r, "auto", best(r)))
                auto_off = _count(have, lambda r: R.worse(r, "auto", best(r)) and not (r["err"]["auto"] or 0) <= 1e-8)
                both = [r for r in have if all((r["err"].get(k) is None or r["err"][k] > R.SIX_DIGITS)
                                               for k in (("regular", "canonical") if single else ("regular",)))
                        and any(r["err"].get(k) is not None for k in ("regular", "canonical"))]
                warned = _count(both, lambda r: r["warned"].get("auto"))
                if single:
                    goods = f"{good('regular')}/{good('canonical')}/{good('auto')}"
                    rais = f"{raised('regular')}/{raised('canonical')}/{raised('auto')}"
                    rc = str(_count(have, lambda r: R.worse(r, "regular", "canonical")))
                    rc_off = str(_count(have, lambda r: R.worse(r, "regular", "canonical")
                                        and not (r["err"]["regular"] or 0) <= 1e-8))
                    cr = str(_count(have, lambda r: R.worse(r, "canonical", "regular")))
                else:
                    goods = f"{good('regular')}/-/{good('auto')}"
                    rais = f"{raised('regular')}/-/{raised('auto')}"
                    rc = cr = rc_off = "-"
                sil = f"{_count(have, lambda r: R.silent(r, 'regular'))}/{_count(have, lambda r: R.silent(r, 'auto'))}"
                out.append(f"{design:8s} {gname:>3s} {kind:20s} {len(sel):5d} {len(sel) - len(have):5d} | "
                           f"{goods:>19s} | {rais:>12s} | {auto_worse:8d} {auto_off:7d} {rc:>11s} {rc_off:>7s} "
                           f"{cr:>11s} | {len(both):9d} "
                           f"{warned:6d} | {sil:>10s}")
    return out


def worst_cases(rows: list[dict], k: int = 12) -> list[str]:
    """The single-input systems where the default route is furthest behind the better route."""
    out = []
    cand = []
    for r in rows:
        e = {a: b for a, b in r["err"].items() if b is not None}
        if "auto" in e and len(e) > 1:
            better = min(v for a, v in e.items() if a != "auto")
            if better < 1e-8 and e["auto"] > 10 * max(better, 1e-16):
                cand.append((e["auto"] / max(better, 1e-16), r))
    for ratio, r in sorted(cand, key=lambda t: -t[0])[:k]:
        errs = " ".join(f"{a}={fmt(v)}" for a, v in r["err"].items())
        out.append(f"  {r['design']:8s} seed={r['seed']} n={r['n']} m={r['m']} {r['kind']:20s} j={r['j']:<3d} "
                   f"{errs}  warned(auto)={r['warned'].get('auto')}  x{ratio:.1e}")
    return out


def run_collection(args: argparse.Namespace) -> None:
    import pickle
    import time

    cases = R.collection(args.seeds, args.per, inputs=(1,))
    if args.per_mimo:
        cases += R.collection(args.seeds, args.per_mimo, inputs=(2, 3))
    refs: dict = {}
    if args.refs and os.path.exists(args.refs):
        with open(args.refs, "rb") as f:
            refs = pickle.load(f)
    t0 = time.perf_counter()
    rows: list[dict] = []
    for i, c in enumerate(cases):
        rows += R.measure(c, refs=refs)
        if args.progress and (i + 1) % 200 == 0:
            print(f"  {i + 1}/{len(cases)} systems, {time.perf_counter() - t0:.0f} s", file=sys.stderr)
    if args.refs:
        with open(args.refs, "wb") as f:
            pickle.dump(refs, f)
    single = sum(1 for c in cases if c["m"] == 1)
    print(f"collection: {len(cases)} systems ({single} with m = 1, {len(cases) - single} with m = 2, 3), seeds "
          f"{args.seeds}, {time.perf_counter() - t0:.0f} s")
    print("errors: place_g the largest relative pole error of the sliding motion, lqsmc ||G - G_ref|| / ||G_ref||, "
          "both against 50-digit references")
    print("\n".join(collection_report(rows)))
    print("\nthe default route furthest behind the better one (m = 1):")
    print("\n".join(worst_cases(rows)) or "  none")
    if args.json:
        import json

        with open(args.json, "w") as f:
            json.dump(rows, f, default=float)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--per-order", type=int, default=3, help="random cases per order, kind and m")
    ap.add_argument("--collection", action="store_true", help="the seeded collection's counts instead of the table")
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4], help="collection seeds")
    ap.add_argument("--per", type=int, default=24, help="collection: single-input systems per seed, order, kind")
    ap.add_argument("--per-mimo", type=int, default=2, help="collection: systems per seed, order, kind, m = 2, 3")
    ap.add_argument("--refs", default="", help="collection: a pickle file caching the lqsmc references")
    ap.add_argument("--json", default="", help="collection: write every row to this JSON file")
    ap.add_argument("--progress", action="store_true")
    ap.add_argument("--report", default="", help="collection: print the counts of rows saved with --json")
    args = ap.parse_args()
    if args.report:
        import json

        with open(args.report) as f:
            saved = json.load(f)
        print("\n".join(collection_report(saved)))
        print("\nthe default route furthest behind the better one (m = 1):")
        print("\n".join(worst_cases(saved)) or "  none")
        return
    if args.collection:
        run_collection(args)
        return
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
