"""The certificates part of ``obdsmc reproduce --certify`` (beyond the thesis): what the designs of Chapter 4 can
claim beyond local stability.

Writes ``certify.md``: for the beam designs of Chapter 4 (full model: the manual surface of Section 4.2.3 and the
two LQ surfaces of Section 4.2.4; the reduced design of Section 4.3 on the full beam), with and without one sample
of observer delay, and for the two-input quadruple tank, the exact quasi-sliding band under a bounded input
disturbance (:func:`obdsmc.band`), the largest disturbance bound that keeps it inside the boundary layer, the
peak ``|u|``, the initial output displacement certified by the region of attraction of the saturated loop
(:func:`obdsmc.region_of_attraction`, verified independently of the solver) and beside it the largest
displacement along the same direction whose simulated run enters the certified ellipsoid (from there the
certificate proves convergence), found by bisection; their ratio is the certificate's conservatism. The study
needs the extra ``obdsmc[certify]`` and its LMI solves and bisections take a few tens of seconds, which is why it
runs only when asked for.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Callable

import numpy as np

from obdsmc import _validate as v
from obdsmc._core import ParameterError
from obdsmc._output import write_lines
from obdsmc.certify import band, region_of_attraction
from obdsmc.control import Controller, simulate
from obdsmc.reproduce.beam import beam_with_observer, section_4_2_designs, section_4_3_controller
from obdsmc.reproduce.mimo import quadruple_tank_designs

__all__ = ["certified_designs", "report", "reproduce_certify"]


def certified_designs() -> list[tuple[str, Controller, Any]]:
    """``(name, controller, true plant)`` of the study: the three Section 4.2 surfaces on the beam, the Section 4.3
    reduced design on the full beam, and the quadruple tank's ``lqsmc`` design (``m = p = 2``)."""
    beam, H = beam_with_observer()
    rows: list[tuple[str, Controller, Any]] = [
        (f"full, {bd.label}, K = {bd.K:g}", Controller(beam, bd.G, H, bd.K, 1.0), beam)
        for bd in section_4_2_designs(beam)]
    rows.append(("reduced lqsmc diag(5, 100) on the full beam", section_4_3_controller(), beam))
    tank, tank_ctls = quadruple_tank_designs()
    name = next(k for k in tank_ctls if k.startswith("lqsmc"))
    rows.append((f"quadruple tank, {name} (m = p = 2)", tank_ctls[name], tank))
    return rows


def report(w_max: float = 0.01, u_max: float = 5.0, *, delays: tuple[int, ...] = (0, 1),
           designs: list[tuple[str, Controller, Any]] | None = None, steps: int = 4000) -> str:
    """The certificates of the designs as a markdown table (``certify.md``).

    For each design, true plant and observer delay: ``rho`` inside the layer, the band under ``|w| <= w_max``
    (:func:`obdsmc.band`), the largest disturbance bound keeping it inside the layer, the peak ``|u|``, the
    certified initial output displacement (:func:`obdsmc.region_of_attraction` with ``u_max`` along the plant
    state of unit first output and least norm, ``xh0 = 0``) and beside it the largest displacement along the same
    direction whose simulated trajectory is shown to converge: it enters the certified ellipsoid within ``steps``
    samples (:meth:`obdsmc.certify.Certificate.values`; from there the certificate proves convergence), found by
    bisection. Their ratio measures the certificate's conservatism.

    Parameters
    ----------
    w_max : float, optional
        Bound of the input disturbance, every input (the units of ``u``).
    u_max : float, optional
        Actuator limit, every input.
    delays : tuple of int, optional
        Observer delays tabulated.
    designs : list of (str, Controller, Model), optional
        ``(name, controller, true plant)`` (default: :func:`certified_designs`).
    steps : int, optional
        Samples simulated per trial.

    Returns
    -------
    str
        Markdown.

    Raises
    ------
    ImportError
        Without the extra ``obdsmc[certify]``.
    ParameterError
        Bad bounds or delays.

    Examples
    --------
    >>> from obdsmc.reproduce import certify
    >>> from obdsmc.reproduce.beam import section_4_3_controller
    >>> ctl = section_4_3_controller()
    >>> md = certify.report(designs=[("reduced", ctl, ctl.model)], delays=(0,), steps=500)
    >>> md.splitlines()[0]
    '# Certificates of the designs'
    """
    wbar = v.scalar(w_max, "w_max")
    umax = v.scalar(u_max, "u_max")
    if wbar <= 0 or umax <= 0:
        raise ParameterError(f"w_max, u_max: must be positive, got {wbar}, {umax}")
    if not v.whole(steps) or steps < 10:
        raise ParameterError(f"steps: must be a whole number >= 10, got {steps!r}")
    rows = certified_designs() if designs is None else designs
    md = ["# Certificates of the designs", "",
          f"Input disturbance `|w| <= {wbar:g}`, actuator limit `u_max = {umax:g}`, regulation (`xd = 0`). "
          "*band*: the exact worst `|s|` inside the layer (`obdsmc.band`, relative tolerance 1e-9) against `phi`; "
          "*largest w*: the largest bound keeping the band inside the layer; *certified*: the initial output "
          "displacement (least-norm plant state, `xh0 = 0`) inside the verified region of attraction "
          "(`obdsmc.region_of_attraction`); *simulated*: the largest displacement along the same direction whose "
          f"simulated run enters that ellipsoid within {steps} samples (bisection); their ratio is the "
          "certificate's conservatism.", "",
          "| design | observer delay | ρ | band / φ | largest w | peak \\|u\\| | certified | simulated | ratio | "
          "solver s |",
          "|---|---|---|---|---|---|---|---|---|---|"]
    for name, ctl, plant in rows:
        mdl = ctl.model
        x_dir = np.linalg.pinv(np.atleast_2d(plant.C))[:, 0]
        for od in delays:
            b = band(ctl, wbar, plant=plant, observer_delay=od)
            if not b.stable:
                md.append(f"| {name} | {od} | {b.rho:.5f} | unstable | – | – | – | – | – | – |")
                continue
            dirs = np.concatenate([x_dir, np.zeros(mdl.n)])[None, :]
            cert = region_of_attraction(ctl, directions=dirs, u_max=umax, plant=plant, observer_delay=od)
            band_txt = f"{np.max(b.band / b.phi):.4g}"
            largest = f"{b.scale * wbar:.4g}"
            peak = f"{np.max(b.u_peak):.4g}"
            if not cert.certified:
                md.append(f"| {name} | {od} | {b.rho:.5f} | {band_txt} | {largest} | {peak} | none ({cert.reason}) "
                          f"| – | – | {cert.solve_time:.2f} |")
                continue

            def enters(r: float) -> bool:
                tr = simulate(ctl, np.zeros((steps + 1, mdl.n)), plant=plant, observer_delay=od, x0=r * x_dir,
                              u_max=umax, divergence_bound=1e12)
                return not tr.diverged and bool(np.min(cert.values(tr)) <= 1.0)

            rc = float(cert.radii[0])
            lo, hi = rc, 2 * rc
            while enters(hi) and hi < 1e6 * rc:
                lo, hi = hi, 2 * hi
            if hi >= 1e6 * rc:
                sim_txt, ratio = f"> {lo:.4g}", f"> {lo / rc:.3g}"
            else:
                for _ in range(30):
                    mid = math.sqrt(lo * hi)
                    lo, hi = (mid, hi) if enters(mid) else (lo, mid)
                    if hi / lo < 1.001:
                        break
                sim_txt, ratio = f"{lo:.4g}", f"{lo / rc:.3g}"
            md.append(f"| {name} | {od} | {b.rho:.5f} | {band_txt} | {largest} | {peak} | {rc:.4g} | {sim_txt} | "
                      f"{ratio} | {cert.solve_time:.2f} |")
    return "\n".join(md) + "\n"


def reproduce_certify(out: Path, *, echo: Callable[[str], object] = print) -> list[Path]:
    """Write ``certify.md`` (:func:`report` with its defaults) to ``out``; return the files written."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    md = report()
    echo(md)
    return [write_lines(out / "certify.md", md.rstrip("\n").split("\n"))]
