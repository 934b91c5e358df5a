"""How far the loop's fixed operation order moved the results: run a set of simulations, save them, and compare
them with the same set run by another build of obdsmc.

The step of obdsmc 0.1 computed every dot product unfused and divided by ``phi`` and ``G B``; since the
lane-generic step it uses fused multiply-adds and multiplies by ``1/phi`` and ``1/(G B)`` (see
``rust/sim/step.rs``). The two orders agree to a few units in the last place per sample; this script measures what
that becomes over whole runs of the thesis's loops:

    git worktree add /tmp/obdsmc-0.1 <commit of 0.1>  # build it in a venv of its own, then, with that build:
    python3 benches/step_drift.py --save /tmp/old.npz
    # with this build:
    python3 benches/step_drift.py --compare /tmp/old.npz

The cases: the Section 4.2 beam with the manual and both LQ designs, observer delays 0 and 1 (the manual design
diverges with one sample: its samples before divergence are compared); the Section 4.3 reduced design against
the full beam; each of those with 5 cm of initial estimation error; a beam run with a disturbance, noise and an
actuator limit; and random stable 3- and 5-state systems. Reported per case: the largest difference of ``y``,
``u`` and ``x`` relative to the largest magnitude of the signal in the run.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

import obdsmc
from obdsmc import models

BEAM_OBSERVER = [0.744 + 0.667j, 0.744 - 0.667j, 0.985 + 0.015j, 0.985 - 0.015j]
REDUCED_OBSERVER = [0.506 + 0.739j, 0.506 - 0.739j]


def cases():
    beam = models.flexible_beam()
    H = obdsmc.observer_gain(beam.A, beam.C, BEAM_OBSERVER)
    designs = {
        "manual": obdsmc.place_g(beam.A, beam.B, [0.6 + 0.2j, 0.6 - 0.2j, 0.7]),
        "lq_identity": obdsmc.lqsmc(beam.A, beam.B, np.eye(4)),
        "lq_thesis": obdsmc.lqsmc(beam.A, beam.B, np.diag([7000.0, 250, 1, 1])),
    }
    xd = obdsmc.xd_lqr(beam, 500)
    for name, G in designs.items():
        ctl = obdsmc.Controller(beam, G, H, 0.25, 1.0)
        for d in (0, 1):
            yield f"beam {name} delay {d}", ctl, xd, dict(observer_delay=d)
        yield f"beam {name} xh0 error", ctl, xd, dict(xh0=[0.05, 0, 0, 0])
    ctl = obdsmc.Controller(beam, designs["lq_thesis"], H, 0.25, 1.0)
    rng = np.random.default_rng(5)
    yield "beam lq_thesis w, v, u_max", ctl, xd, dict(disturbance=0.1 * rng.standard_normal(500),
                                                        noise=1e-3 * rng.standard_normal(500), u_max=20.0)
    red = models.reduced_beam()
    rctl = obdsmc.Controller(red, obdsmc.lqsmc(red.A, red.B, np.diag([5.0, 100])),
                             obdsmc.observer_gain(red.A, red.C, REDUCED_OBSERVER), 0.25, 1.0)
    for d in (0, 1):
        yield f"reduced on the beam delay {d}", rctl, obdsmc.xd_lqr(red, 500), dict(plant=beam, observer_delay=d)
    for n in (3, 5):
        r = np.random.default_rng(n)
        A = 0.9 * np.linalg.qr(r.standard_normal((n, n)))[0]
        B, C = r.standard_normal(n), r.standard_normal(n)
        m = obdsmc.Model(A, B, C, 0.1)
        G = obdsmc.lqsmc(A, B, np.eye(n))
        H = obdsmc.observer_gain(A, C, np.linspace(0.2, 0.5, n))
        yield f"random n={n}", obdsmc.Controller(m, G, H, 0.2, 0.5), obdsmc.xd_lqr(m, 300, settling_time=2.0), dict(observer_delay=1)


def numpy_loop(ctl, xd, plant=None, observer_delay=0, xh0=None, disturbance=None, noise=None, u_max=None):
    """The loop from its equations in plain NumPy (unfused dot products, divisions): an independent yardstick
    for how far two correct orders of the same arithmetic drift apart on each case."""
    m = ctl.model
    p = m if plant is None else plant
    A, B, C, G, H, K, phi = m.A, m.B, m.C, ctl.G, ctl.H, ctl.K, ctl.phi
    F = A - np.outer(H, C)
    n, N = A.shape[0], xd.shape[0] - 1
    w = np.zeros(N) if disturbance is None else np.asarray(disturbance)
    v = np.zeros(N) if noise is None else np.asarray(noise)
    x, xh = np.zeros(p.n), np.zeros(n) if xh0 is None else np.asarray(xh0, dtype=float)
    us, ys, xs = [], [], []
    for k in range(N):
        y = p.C @ x + v[k]
        if k >= 1:
            j = k - 1 - observer_delay
            xh = F @ xh + B * (us[j] if j >= 0 else 0.0) + H * (ys[j] if j >= 0 else 0.0)
        s = G @ (xd[k] - xh)
        u = (G @ ((np.eye(n) - A) @ xh + xd[k + 1] - xd[k]) + K * np.clip(s / phi, -1, 1)) / (G @ B)
        if u_max is not None:
            u = float(np.clip(u, -u_max, u_max))
        x_next = p.A @ x + p.B * (u + w[k])
        if not (np.all(np.abs(x_next) <= 1e6) and np.all(np.abs(xh) <= 1e6)):
            break
        xs.append(x)
        us.append(u)
        ys.append(y)
        x = x_next
    return np.array(ys), np.array(us), np.reshape(xs, (len(xs), p.n))


def run_all(independent=False):
    out = {}
    for name, ctl, xd, kw in cases():
        if independent:
            out[name + "|y"], out[name + "|u"], out[name + "|x"] = numpy_loop(ctl, xd, **kw)
            continue
        tr = obdsmc.simulate(ctl, xd, **kw)
        out[name + "|y"], out[name + "|u"], out[name + "|x"] = tr.y, tr.u, tr.x
    return out


def relative(a, b):
    n = min(len(a), len(b))
    a, b = a[:n], b[:n]
    if not b.size:
        return 0.0
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    g = ap.add_mutually_exclusive_group(required=True)
    g.add_argument("--save", metavar="FILE", help="run the cases with this build and save them")
    g.add_argument("--compare", metavar="FILE", help="run the cases and compare with a saved run")
    args = ap.parse_args(argv)
    now = run_all()
    if args.save:
        np.savez(args.save, **now)
        print(f"saved {len(now) // 3} cases to {args.save}")
        return 0
    old = np.load(args.compare)
    ref = run_all(independent=True)
    worst = worst_ref = 0.0
    print("relative difference (largest |difference| / largest |signal| of the run) of this build against the saved")
    print("run, and, in the last column, of the saved run against an independent NumPy loop (y, u, x together):")
    print(f"{'case':34s} {'len':>5s} {'y':>9s} {'u':>9s} {'x':>9s} {'NumPy':>9s}")
    for key in sorted({k.rsplit('|', 1)[0] for k in now}):
        n = min(len(now[key + "|y"]), len(old[key + "|y"]))
        row = [relative(now[key + "|" + sig], old[key + "|" + sig]) for sig in "yux"]
        base = max(relative(old[key + "|" + sig], ref[key + "|" + sig]) for sig in "yux")
        worst, worst_ref = max(worst, max(row)), max(worst_ref, base)
        print(f"{key:34s} {n:5d} " + " ".join(f"{r:9.1e}" for r in row) + f" {base:9.1e}")
    print(f"largest difference from the saved run: {worst:.1e}; of the saved run from NumPy: {worst_ref:.1e}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
