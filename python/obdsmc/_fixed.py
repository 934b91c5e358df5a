"""The controller in fixed point (q31, q15): the scaling chosen from a trajectory's ranges, the step as integer
arithmetic written once as a plan that both the Python model and the generated C follow.

Every signal entry ``v`` is an integer ``V`` of the word (32 or 16 bits) with its own number of fractional bits
``f``: ``v = V 2^-f``, ``f`` the largest with ``margin * range <= (2^(W-1) - 1) 2^-f`` (``range`` the largest
``|v|`` on the trajectory; ``margin`` the headroom). Coefficients are integers of the word with their own ``f``
(the most bits that fit). A dot product ``d = sum_j c_j x_j`` accumulates in 64 bits with ``G`` guard bits below
``d``'s format (22 for q31, 8 for q15): each product ``C_j X_j`` (exact in 64 bits) is shifted to ``f_d + G``
fractional bits, rounding half up, and added with saturation; the sum is shifted to ``f_d``, rounded, and
saturated to the word. The law's ``sat(s / phi)`` lives in ``f = W - 2`` (``|z| <= 1``).

The switching laws, each its vector ``pre`` before ``(G B)^-1`` as one dot product with
``eq = G (I - A) xp + (G x_d(k+1) - G x_d(k))``: the boundary-layer law ``K sat(s / phi) + eq``; Gao's
``(q Ts) s + (epsilon Ts) sgn(s) + eq`` with ``sgn(s)`` in ``{-1, 0, 1}`` (``f = 0``); the implicit law
``proj_[-K, K](s) + eq``, ``s`` clamped to ``K`` rounded to the format of ``s``; Su et al.'s ``s + eq``, then
``u = (G B)^-1 pre`` at ``k = 0`` and ``u = (G B)^-1 pre + (G B)^-1 s + r(k-1)`` (one accumulator) after, the
limits, and the memory ``r(k) = u(k) - (G B)^-1 pre`` in a format of its own (its range on the trajectory).
Bartoszewicz's law and the super-twisting law are refused (:data:`REFUSED`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from obdsmc._typing import F64

#: The switching laws the fixed-point step runs: each law's vector before ``(G B)^-1`` is one dot product of
#: constant coefficients (``K``, ``q Ts``, ``epsilon Ts``, ``1``) with signals and a clamp or a sign, and Su et
#: al.'s estimate two more (``u`` and the memory ``r``), all within the scheme above.
LAWS = ("boundary_layer", "gao", "su", "implicit")

#: Why a law is not run in fixed point.
REFUSED = {
    "bartoszewicz": ("its reference s_d(k+1) = s(0) max(k* - k - 1, 0) / k* scales s(0) by a ratio that changes "
                     "every sample, a division the fixed-point scheme (constant coefficients, products accumulated "
                     "in 64 bits, and the error analysis of fixed_point_check) does not have"),
    "super_twisting": ("its step rho = 2 c / (a + sqrt(a^2 + 4 c)), c = max(|zeta| - b, 0), takes a square root and "
                       "divides by a signal every sample, operations the fixed-point scheme (constant coefficients, "
                       "products accumulated in 64 bits, and the error analysis of fixed_point_check) does not "
                       "have"),
}

I64_MAX = 2**63 - 1
I64_MIN = -(2**63)
WORDS = {"q31": 32, "q15": 16}
GUARD = {32: 22, 16: 8}


def require_law(law: str, scalar: str) -> None:
    """Refuses, naming ``scalar`` and the law, a law the fixed-point step does not run."""
    if law not in LAWS:
        from obdsmc._core import ParameterError

        raise ParameterError(f"scalar: fixed point ({scalar!r}) runs the laws {', '.join(map(repr, LAWS))}, not "
                             f"law={law!r}: {REFUSED.get(law, 'unknown law')}; export it with scalar='double' or "
                             f"'float'")


def sat64(a: int) -> int:
    return I64_MAX if a > I64_MAX else I64_MIN if a < I64_MIN else a


def qshr(a: int, s: int) -> int:
    """``a 2^-s`` rounded half up (``s > 0``) or ``a 2^|s|`` (``s < 0``), saturated to 64 bits."""
    if s >= 64:
        return 0
    if s > 0:
        return sat64(a + (1 << (s - 1))) >> s
    if s == 0:
        return a
    k = -s
    if k >= 63:
        return 0 if a == 0 else (I64_MAX if a > 0 else I64_MIN)
    lim = I64_MAX >> k
    if a > lim:
        return I64_MAX
    if a < -lim - 1:
        return I64_MIN
    return a << k


def coefficient(c: float, word: int) -> tuple[int, int]:
    """``c`` as ``(C, f)`` with ``|C| <= 2^(W-1) - 1``, ``c ~ C 2^-f``, the most fractional bits that fit."""
    if c == 0:
        return 0, 0
    _, e = math.frexp(c)
    f = word - 1 - e
    q = round(c * 2.0**f)
    if abs(q) > 2 ** (word - 1) - 1:
        f -= 1
        q = round(c * 2.0**f)
    return int(q), f


def signal_frac(r: float, word: int, margin: float) -> int:
    """The fractional bits of a signal of range ``r`` with headroom ``margin``."""
    r = r if r > 0 and math.isfinite(r) else 1.0
    return math.floor(math.log2((2 ** (word - 1) - 1) / (margin * r)))


@dataclass
class Plan:
    """The scaling of one controller in one word: fractional bits of every signal entry and the integer
    coefficients with theirs."""

    word: int
    margin: float
    n: int
    m: int
    p: int
    d: int
    dc: int
    predict: int
    frac: dict[str, list[int]]
    ranges: dict[str, F64]
    coef: dict[str, list[list[tuple[int, int]]]]
    u_max: list[int] | None
    xh0: list[int]
    law: str = "boundary_layer"
    #: the implicit law's bound K_i in the format of s_i
    k_s: list[int] = field(default_factory=list)

    @property
    def guard(self) -> int:
        return GUARD[self.word]

    def headroom(self) -> dict[str, list[float]]:
        """Per signal entry: the largest representable value over the largest on the trajectory."""
        top = 2 ** (self.word - 1) - 1
        return {k: [top * 2.0 ** -f / r if r > 0 else math.inf for f, r in zip(self.frac[k], self.ranges[k])]
                for k in self.ranges}


def _ranges(coef: dict[str, Any], tr: Any, u_max: F64 | None) -> dict[str, F64]:
    """The largest magnitude of each signal entry on the trajectory ``tr`` (estimates, prediction, ``G x_d``,
    ``s``, the law's vector before ``(G B)^-1``, ``u``, ``y``, ``x_d``)."""
    n, m, p = int(coef["n"]), int(coef["m"]), int(coef["p"])
    d, dc, predict = int(coef["observer_delay"]), int(coef["computation_delay"]), int(coef["predict"])
    A, B, G, GM = (np.asarray(coef[k]) for k in ("A", "B", "G", "GM"))
    K, inv_phi = np.asarray(coef["K"]), np.asarray(coef["inv_phi"])
    N = len(tr.t)
    xd = tr.xd_full[:N + 1].reshape(N + 1, n)
    xh = tr.xh.reshape(N, n)
    u = tr.u.reshape(N, m)
    s = tr.s.reshape(N, m)
    y = tr.y.reshape(N, p)
    uc = np.vstack([np.zeros((dc, m)), u])[:N]  # u_c(k) = u(k - d_c)
    est = xh.copy()
    if predict:
        for k in range(N):
            z = xh[k]
            for j in range(1, predict + 1):
                i = k - d - 1 + j
                z = A @ z + B @ (uc[i] if i >= 0 else np.zeros(m))
            est[k] = z
    gxd = xd @ G.T
    eq = est @ GM.T + (gxd[1:] - gxd[:-1])
    law = str(coef.get("law", "boundary_layer"))
    extra: dict[str, F64] = {}
    if law == "gao":
        pre = eq + np.asarray(coef["q_ts"]) * s + np.asarray(coef["epsilon_ts"]) * np.sign(s)
    elif law == "implicit":
        pre = eq + np.clip(s, -K, K)
    elif law == "su":
        pre = eq + s
        # the memory r(k) = u(k) - (G B)^-1 pre(k)
        extra["r"] = u - pre @ np.asarray(coef["inv_GB"]).T
    else:
        pre = np.clip(s * inv_phi, -1, 1) * K + eq
    top = np.abs(u).max(axis=0) if N else np.zeros(m)
    if u_max is not None:
        top = np.maximum(top, u_max)

    def amax(a: F64) -> F64:
        return np.abs(a).max(axis=0) if len(a) else np.zeros(a.shape[1])

    return {"xd": amax(xd), "y": amax(y), "xh": np.maximum(amax(xh), amax(est)), "gxd": amax(gxd), "s": amax(s),
            "pre": amax(pre), "u": top, **{k: amax(a) for k, a in extra.items()}}


def make_plan(coef: dict[str, Any], tr: Any, word: int, margin: float, xh0: F64) -> Plan:
    """The scaling of the controller of ``coef`` (``_core.controller_coefficients``) from the trajectory ``tr``."""
    u_max = None if coef["u_max"] is None else np.asarray(coef["u_max"])
    ranges = _ranges(coef, tr, u_max)
    ranges["xh"] = np.maximum(ranges["xh"], np.abs(xh0))
    frac = {k: [signal_frac(float(r), word, margin) for r in v] for k, v in ranges.items()}
    q = {k: [[coefficient(float(c), word) for c in row] for row in np.atleast_2d(np.asarray(coef[key]))]
         for k, key in (("F", "F"), ("A", "A"), ("B", "B"), ("H", "H"), ("G", "G"), ("GM", "GM"),
                        ("INV_GB", "inv_GB"))}
    q["K"] = [[coefficient(float(c), word)] for c in coef["K"]]
    q["INV_PHI"] = [[coefficient(float(c), word)] for c in coef["inv_phi"]]
    law = str(coef.get("law", "boundary_layer"))
    if law == "gao":
        q["QT"] = [[coefficient(float(c), word)] for c in coef["q_ts"]]
        q["ET"] = [[coefficient(float(c), word)] for c in coef["epsilon_ts"]]
    top = 2 ** (word - 1) - 1
    lim = None if u_max is None else [min(top, int(math.floor(float(u) * 2.0 ** f + 0.5)))
                                      for u, f in zip(u_max, frac["u"])]
    x0 = [max(-top - 1, min(top, int(math.floor(float(v) * 2.0 ** f + 0.5)))) for v, f in zip(xh0, frac["xh"])]
    k_s = ([min(top, int(math.floor(float(k) * 2.0 ** f + 0.5))) for k, f in zip(coef["K"], frac["s"])]
           if law == "implicit" else [])
    return Plan(word=word, margin=margin, n=int(coef["n"]), m=int(coef["m"]), p=int(coef["p"]),
                d=int(coef["observer_delay"]), dc=int(coef["computation_delay"]), predict=int(coef["predict"]),
                frac=frac, ranges=ranges, coef=q, u_max=lim, xh0=x0, law=law, k_s=k_s)


def quantize(values: F64, fracs: list[int], word: int) -> list[int]:
    """Signal values to integers of the word (rounded half up, saturated)."""
    top = 2 ** (word - 1) - 1
    return [max(-top - 1, min(top, int(math.floor(float(v) * 2.0 ** f + 0.5)))) for v, f in zip(values, fracs)]


# ---------------------------------------------------------------------------------------------------------------
# The terms of every dot product, shared by the Python model and the C generator


def _terms(plan: Plan) -> dict[str, Any]:
    """For every dot product of the step, its destination's fractional bits and its terms
    ``(C, shift, operand)``: the operand an index into a signal, the shift that takes ``C X`` to the
    accumulator's format."""
    n, m, p, G = plan.n, plan.m, plan.p, plan.guard
    fr, c = plan.frac, plan.coef
    fz = plan.word - 2

    def term(cf: tuple[int, int], fx: int, fd: int, operand: Any) -> tuple[int, int, Any]:
        return cf[0], cf[1] + fx - (fd + G), operand

    one = (1, 0)
    minus = (-1, 0)
    out: dict[str, Any] = {"fz": fz}
    out["gxd"] = [(fr["gxd"][i], [term(c["G"][i][j], fr["xd"][j], fr["gxd"][i], j) for j in range(n)])
                  for i in range(m)]
    out["observer"] = [(fr["xh"][i],
                        [term(c["B"][i][j], fr["u"][j], fr["xh"][i], ("u", j)) for j in range(m)]
                        + [term(c["H"][i][l], fr["y"][l], fr["xh"][i], ("y", l)) for l in range(p)]
                        + [term(c["F"][i][j], fr["xh"][j], fr["xh"][i], ("x", j)) for j in range(n)])
                       for i in range(n)]
    out["predictor"] = [(fr["xh"][i],
                         [term(c["A"][i][j], fr["xh"][j], fr["xh"][i], ("x", j)) for j in range(n)]
                         + [term(c["B"][i][j], fr["u"][j], fr["xh"][i], ("u", j)) for j in range(m)])
                        for i in range(n)]
    out["s"] = [(fr["s"][i], [term(one, fr["gxd"][i], fr["s"][i], ("g", i))]
                 + [term((-c["G"][i][j][0], c["G"][i][j][1]), fr["xh"][j], fr["s"][i], ("x", j))
                    for j in range(n)]) for i in range(m)]
    out["z"] = [(fz, [term(c["INV_PHI"][i][0], fr["s"][i], fz, ("s", i))]) for i in range(m)]
    # each law's own terms of its vector before (G B)^-1, then eq = G (I - A) xp + (G x_d(k+1) - G x_d(k))
    law = plan.law
    if law == "gao":  # q Ts s + epsilon Ts sgn(s), sgn(s) in {-1, 0, 1} with f = 0
        own = [[term(c["QT"][i][0], fr["s"][i], fr["pre"][i], ("s", i)),
                term(c["ET"][i][0], 0, fr["pre"][i], ("sg", i))] for i in range(m)]
    elif law == "implicit":  # proj_[-K, K](s), in the format of s
        own = [[term(one, fr["s"][i], fr["pre"][i], ("zc", i))] for i in range(m)]
    elif law == "su":  # s
        own = [[term(one, fr["s"][i], fr["pre"][i], ("s", i))] for i in range(m)]
    else:  # K sat(s / phi)
        own = [[term(c["K"][i][0], fz, fr["pre"][i], ("z", i))] for i in range(m)]
    out["pre"] = [(fr["pre"][i], own[i]
                   + [term(c["GM"][i][j], fr["xh"][j], fr["pre"][i], ("x", j)) for j in range(n)]
                   + [term(one, fr["gxd"][i], fr["pre"][i], ("g1", i)), term(minus, fr["gxd"][i], fr["pre"][i],
                                                                              ("g", i))]) for i in range(m)]
    out["u"] = [(fr["u"][i], [term(c["INV_GB"][i][j], fr["pre"][j], fr["u"][i], ("pre", j)) for j in range(m)])
                for i in range(m)]
    if law == "su":
        # k >= 1: u = (G B)^-1 pre + (G B)^-1 s + r(k-1) in one accumulator; then r(k) = u(k) - (G B)^-1 pre
        out["u_su"] = [(fr["u"][i], out["u"][i][1]
                        + [term(c["INV_GB"][i][j], fr["s"][j], fr["u"][i], ("s", j)) for j in range(m)]
                        + [term(one, fr["r"][i], fr["u"][i], ("r", i))]) for i in range(m)]
        out["r"] = [(fr["r"][i], [term(one, fr["u"][i], fr["r"][i], ("u", i))]
                     + [term((-c["INV_GB"][i][j][0], c["INV_GB"][i][j][1]), fr["pre"][j], fr["r"][i], ("pre", j))
                        for j in range(m)]) for i in range(m)]
    return out


@dataclass
class Model:
    """The fixed-point step in Python integers: the specification the generated C follows bit for bit."""

    plan: Plan
    overflows: int = 0
    terms: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.terms = _terms(self.plan)
        self.reset()

    def reset(self) -> None:
        pl = self.plan
        self.started = False
        self.xh = list(pl.xh0)
        self.gxd = [0] * pl.m
        self.s = [0] * pl.m
        self.u_obs = [[0] * pl.m for _ in range(pl.d + 1)]
        self.y_obs = [[0] * pl.p for _ in range(pl.d + 1)]
        self.u_in = [[0] * pl.m for _ in range(pl.dc + 1)]
        self.r = [0] * pl.m
        self.obs_head = 0
        self.in_head = 0

    def _dot(self, fd: int, terms: list[tuple[int, int, Any]], value: Any, *, counted: bool = True) -> int:
        acc = 0
        for c, shift, operand in terms:
            t = qshr(c * value(operand), shift)
            total = acc + t
            acc = sat64(total)
            if counted and (acc != total or t in (I64_MAX, I64_MIN)):
                self.overflows += 1
        r = qshr(acc, self.plan.guard)
        top = 2 ** (self.plan.word - 1) - 1
        out = max(-top - 1, min(top, r))
        if counted and out != r:
            self.overflows += 1
        return out

    def step(self, y: list[int], xd_k: list[int], xd_k1: list[int]) -> list[int]:
        pl, T = self.plan, self.terms
        if not self.started:
            self.gxd = [self._dot(fd, ts, lambda j: xd_k[j]) for fd, ts in T["gxd"]]
        if self.started:
            uo, yo, xh = self.u_obs[self.obs_head], self.y_obs[self.obs_head], list(self.xh)
            src = {"u": uo, "y": yo, "x": xh}
            self.xh = [self._dot(fd, ts, lambda o: src[o[0]][o[1]]) for fd, ts in T["observer"]]
        est = list(self.xh)
        for q in range(1, pl.predict + 1):
            uc = self.u_obs[(self.obs_head + q) % (pl.d + 1)]
            z = list(est)
            src = {"u": uc, "x": z}
            est = [self._dot(fd, ts, lambda o: src[o[0]][o[1]]) for fd, ts in T["predictor"]]
        gxd1 = [self._dot(fd, ts, lambda j: xd_k1[j]) for fd, ts in T["gxd"]]
        src2: dict[str, Any] = {"x": est, "g": self.gxd, "g1": gxd1}
        s = [self._dot(fd, ts, lambda o: src2[o[0]][o[1]]) for fd, ts in T["s"]]
        src2["s"] = s
        if pl.law == "gao":
            src2["sg"] = [1 if si > 0 else -1 if si < 0 else 0 for si in s]
        elif pl.law == "implicit":
            src2["zc"] = [max(-k, min(k, si)) for si, k in zip(s, pl.k_s)]
        elif pl.law == "boundary_layer":
            one = 1 << T["fz"]
            src2["z"] = [max(-one, min(one, self._dot(fd, ts, lambda o: src2[o[0]][o[1]], counted=False)))
                         for fd, ts in T["z"]]
        pre = [self._dot(fd, ts, lambda o: src2[o[0]][o[1]]) for fd, ts in T["pre"]]
        src2["pre"] = pre
        src2["r"] = self.r
        limited = pl.u_max is not None
        terms_u = T["u_su"] if pl.law == "su" and self.started else T["u"]
        u = [self._dot(fd, ts, lambda o: src2[o[0]][o[1]], counted=not limited) for fd, ts in terms_u]
        if pl.u_max is not None:
            u = [max(-lim, min(lim, ui)) for ui, lim in zip(u, pl.u_max)]
        if pl.law == "su":
            src2["u"] = u
            self.r = [self._dot(fd, ts, lambda o: src2[o[0]][o[1]]) for fd, ts in T["r"]]
        self.s, self.gxd = s, gxd1
        self.u_in[self.in_head] = list(u)
        self.in_head = (self.in_head + 1) % (pl.dc + 1)
        self.u_obs[self.obs_head] = list(self.u_in[self.in_head])
        self.y_obs[self.obs_head] = list(y)
        self.obs_head = (self.obs_head + 1) % (pl.d + 1)
        self.started = True
        return u


# ---------------------------------------------------------------------------------------------------------------
# C


def render(plan: Plan, name: str, about: str) -> tuple[str, str]:
    """The header and the source of the fixed-point controller."""
    P = name.upper()
    W = plan.word
    it = f"int{W}_t"
    T = _terms(plan)
    n, m, p = plan.n, plan.m, plan.p
    top = 2 ** (W - 1) - 1
    head = plan.headroom()
    lines = []
    for key, what in (("y", "y (measurement)"), ("xd", "x_d (desired state)"), ("u", "u (control)"),
                      ("xh", "xh (estimate and prediction)"), ("gxd", "G x_d"), ("s", "s (sliding variable)"),
                      ("pre", "the law's vector before (G B)^-1"), ("r", "r (the estimate's memory)")):
        if key not in plan.frac:
            continue
        for i, (f, r) in enumerate(zip(plan.frac[key], plan.ranges[key])):
            lines.append(f" *   {what:<34} [{i}]  frac {f:>3}  range {float(r):<12.6g} headroom "
                         f"{head[key][i]:.3g}")
    scaling = "\n".join(lines)
    macros = "\n".join(f"#define {P}_{key.upper()}_FRAC_{i} {f}" for key in ("y", "xd", "u", "xh")
                       for i, f in enumerate(plan.frac[key]))
    header = f"""/*
 * {name}.h: the observer-based discrete sliding mode controller in fixed point (q{W - 1}), one sample at a time.
 *
{about} *
 * Every signal entry v is an integer V of {W} bits with its own fractional bits f: v = V * 2^-f. The scaling
 * was chosen from the ranges of a simulated trajectory with a headroom of {plan.margin:g} (the largest
 * representable value over the largest seen):
{scaling}
 * Dot products accumulate in 64 bits with {plan.guard} guard bits, rounding half up; every result saturates.
 * Give y and x_d in their formats ({P}_Y_FRAC_i, {P}_XD_FRAC_i); u comes in {P}_U_FRAC_i.
 */
#ifndef {P}_H
#define {P}_H

#include <stdint.h>

#define {P}_N {n}  /* model order */
#define {P}_M {m}  /* inputs */
#define {P}_P {p}  /* outputs */
#define {P}_OBSERVER_DELAY {plan.d}
#define {P}_COMPUTATION_DELAY {plan.dc}
#define {P}_PREDICT {plan.predict}
#define {P}_OBS_SLOTS {plan.d + 1}
#define {P}_IN_SLOTS {plan.dc + 1}
{macros}

typedef {it} {name}_real;

typedef struct {{
    int started;
    unsigned int obs_head;
    unsigned int in_head;
    {name}_real xh[{P}_N];
    {name}_real gxd[{P}_M];
    {name}_real s[{P}_M];
{f"    {name}_real r[{P}_M];{chr(10)}" if plan.law == "su" else ""}    {name}_real u_obs[{P}_OBS_SLOTS * {P}_M];
    {name}_real y_obs[{P}_OBS_SLOTS * {P}_P];
    {name}_real u_in[{P}_IN_SLOTS * {P}_M];
}} {name}_state;

void {name}_init({name}_state *st);
void {name}_step({name}_state *st, const {name}_real y[{P}_P], const {name}_real xd_k[{P}_N],
{' ' * (len(name) + 10)}const {name}_real xd_k1[{P}_N], {name}_real u[{P}_M]);
void {name}_applied(const {name}_state *st, {name}_real u[{P}_M]);

#endif /* {P}_H */
"""

    def dot(dest: str, fd_terms: tuple[int, list[tuple[int, int, Any]]], operand: Any, indent: str = "    ") -> str:
        _, ts = fd_terms
        body = [f"{indent}acc = 0;"]
        for c, shift, o in ts:
            body.append(f"{indent}acc = q_add(acc, q_shr((int64_t){c} * {operand(o)}, {shift}));")
        body.append(f"{indent}{dest} = q_word(q_shr(acc, {plan.guard}));")
        return "\n".join(body) + "\n"

    gx = "".join(dot(f"st->gxd[{i}]", T["gxd"][i], lambda j: f"xd_k[{j}]", "        ") for i in range(m))
    obs_src = {"u": "uo", "y": "yo", "x": "x"}
    obs = "".join(dot(f"st->xh[{i}]", T["observer"][i], lambda o: f"{obs_src[o[0]]}[{o[1]}]", "        ")
                  for i in range(n))
    pred = ""
    if plan.predict:
        pred_src = {"u": "uc", "x": "z"}
        pred = (f"    for (q = 1; q <= {P}_PREDICT; ++q) {{\n"
                f"        unsigned int idx = st->obs_head + q;\n        const {it} *uc;\n"
                f"        if (idx >= {P}_OBS_SLOTS) {{\n            idx -= {P}_OBS_SLOTS;\n        }}\n"
                f"        uc = &st->u_obs[idx * {P}_M];\n"
                f"        for (i = 0; i < {P}_N; ++i) {{\n            z[i] = est[i];\n        }}\n"
                + "".join(dot(f"est[{i}]", T["predictor"][i], lambda o: f"{pred_src[o[0]]}[{o[1]}]", "        ")
                          for i in range(n)) + "    }\n")
    src = {"x": "est", "g": "st->gxd", "g1": "gxd1", "s": "s", "z": "z1", "sg": "z1", "zc": "z1", "pre": "pre",
           "r": "st->r", "u": "u"}
    law = "".join(dot(f"gxd1[{i}]", T["gxd"][i], lambda j: f"xd_k1[{j}]") for i in range(m))
    law += "".join(dot(f"s[{i}]", T["s"][i], lambda o: f"{src[o[0]]}[{o[1]}]") for i in range(m))
    one = 1 << T["fz"]
    for i in range(m):
        if plan.law == "boundary_layer":  # sat(s / phi) in f = W - 2
            law += dot(f"z1[{i}]", T["z"][i], lambda o: f"{src[o[0]]}[{o[1]}]")
            law += f"    z1[{i}] = z1[{i}] > {one} ? {one} : z1[{i}] < -{one} ? -{one} : z1[{i}];\n"
        elif plan.law == "gao":  # sgn(s)
            law += f"    z1[{i}] = s[{i}] > 0 ? 1 : s[{i}] < 0 ? -1 : 0;\n"
        elif plan.law == "implicit":  # proj_[-K, K](s), K in the format of s
            k = plan.k_s[i]
            law += f"    z1[{i}] = s[{i}] > {k} ? {k} : s[{i}] < -{k} ? -{k} : s[{i}];\n"
    law += "".join(dot(f"pre[{i}]", T["pre"][i], lambda o: f"{src[o[0]]}[{o[1]}]") for i in range(m))

    def controls(key: str, indent: str) -> str:
        text = ""
        for i in range(m):
            text += dot(f"u[{i}]", T[key][i], lambda o: f"{src[o[0]]}[{o[1]}]", indent)
            if plan.u_max is not None:
                lim = plan.u_max[i]
                text += f"{indent}u[{i}] = u[{i}] > {lim} ? {lim} : u[{i}] < -{lim} ? -{lim} : u[{i}];\n"
        return text

    if plan.law == "su":
        # k >= 1: u = (G B)^-1 (pre + s) + r(k-1); then the memory r(k) = u(k) - (G B)^-1 pre
        law += (f"    if (st->started) {{\n{controls('u_su', '        ')}    }} else {{\n"
                f"{controls('u', '        ')}    }}\n")
        law += "".join(dot(f"st->r[{i}]", T["r"][i], lambda o: f"{src[o[0]]}[{o[1]}]") for i in range(m))
    else:
        law += controls("u", "    ")
    xh0 = ", ".join(str(v) for v in plan.xh0)
    source = f"""/*
 * {name}.c: one sample of the observer-based discrete sliding mode loop in fixed point (see {name}.h).
 *
{about} */
#include <stdint.h>

#include "{name}.h"

static const {it} XH0[{n}] = {{{xh0}}};

/* a + b, saturated to 64 bits */
static int64_t q_add(int64_t a, int64_t b)
{{
    if (b > 0 && a > INT64_MAX - b) {{
        return INT64_MAX;
    }}
    if (b < 0 && a < INT64_MIN - b) {{
        return INT64_MIN;
    }}
    return a + b;
}}

/* a * 2^-s rounded half up (s > 0), or a * 2^-s exactly (s <= 0); saturated to 64 bits */
static int64_t q_shr(int64_t a, int s)
{{
    int64_t t, lim;
    if (s >= 64) {{
        return 0;
    }}
    if (s > 0) {{
        t = q_add(a, (int64_t)1 << (s - 1));
        return t >= 0 ? t >> s : -((-(t + 1)) >> s) - 1;
    }}
    if (s == 0) {{
        return a;
    }}
    if (-s >= 63) {{
        return a == 0 ? 0 : a > 0 ? INT64_MAX : INT64_MIN;
    }}
    lim = INT64_MAX >> -s;
    if (a > lim) {{
        return INT64_MAX;
    }}
    if (a < -lim - 1) {{
        return INT64_MIN;
    }}
    return a * ((int64_t)1 << -s);
}}

/* to the word, saturated */
static {it} q_word(int64_t a)
{{
    return ({it})(a > {top} ? {top} : a < -{top} - 1 ? -{top} - 1 : a);
}}

void {name}_init({name}_state *st)
{{
    unsigned int i;
    st->started = 0;
    st->obs_head = 0;
    st->in_head = 0;
    for (i = 0; i < {P}_N; ++i) {{
        st->xh[i] = XH0[i];
    }}
    for (i = 0; i < {P}_M; ++i) {{
        st->gxd[i] = 0;
        st->s[i] = 0;
{"        st->r[i] = 0;" + chr(10) if plan.law == "su" else ""}    }}
    for (i = 0; i < {P}_OBS_SLOTS * {P}_M; ++i) {{
        st->u_obs[i] = 0;
    }}
    for (i = 0; i < {P}_OBS_SLOTS * {P}_P; ++i) {{
        st->y_obs[i] = 0;
    }}
    for (i = 0; i < {P}_IN_SLOTS * {P}_M; ++i) {{
        st->u_in[i] = 0;
    }}
}}

void {name}_step({name}_state *st, const {it} y[{P}_P], const {it} xd_k[{P}_N],
{' ' * (len(name) + 10)}const {it} xd_k1[{P}_N], {it} u[{P}_M])
{{
    int64_t acc;
    {it} est[{P}_N], gxd1[{P}_M], s[{P}_M], {"" if plan.law == "su" else f"z1[{P}_M], "}pre[{P}_M];
    unsigned int i, oh;
{f"    {it} z[{P}_N];{chr(10)}    unsigned int q;{chr(10)}" if plan.predict else ""}    if (!st->started) {{
{gx}    }}
    if (st->started) {{
        const {it} *uo = &st->u_obs[st->obs_head * {P}_M];
        const {it} *yo = &st->y_obs[st->obs_head * {P}_P];
        {it} x[{P}_N];
        for (i = 0; i < {P}_N; ++i) {{
            x[i] = st->xh[i];
        }}
{obs}    }}
    for (i = 0; i < {P}_N; ++i) {{
        est[i] = st->xh[i];
    }}
{pred}{law}    for (i = 0; i < {P}_M; ++i) {{
        st->s[i] = s[i];
        st->gxd[i] = gxd1[i];
        st->u_in[st->in_head * {P}_M + i] = u[i];
    }}
{line_tail(name, P, it, "i")}"""
    return header, source


def line_tail(name: str, P: str, real: str, var: str, extra: str = "") -> str:
    """The C text that ends a generated ``step`` and defines ``applied``: the input line's head advanced, the oldest
    observer slot given ``u_c(k) = u(k - d_c)`` and ``y(k)``, and ``applied`` reading ``u_c(k)`` back. ``P`` is the
    macro prefix, ``real`` the scalar type, ``var`` the step's declared loop variable, ``extra`` C text run once
    the oldest slot holds ``u_c(k)`` and before the observer line's head moves on (the running sum's update);
    shared by the floating-point and the fixed-point exports."""
    v = var
    return f"""    st->in_head = st->in_head + 1 == {P}_IN_SLOTS ? 0 : st->in_head + 1;
    /* the oldest observer slot takes u_c(k) = u(k - d_c) (the oldest of the input line) and y(k) */
    oh = st->obs_head;
    for ({v} = 0; {v} < {P}_M; ++{v}) {{
        st->u_obs[oh * {P}_M + {v}] = st->u_in[st->in_head * {P}_M + {v}];
    }}
{extra}    for ({v} = 0; {v} < {P}_P; ++{v}) {{
        st->y_obs[oh * {P}_P + {v}] = y[{v}];
    }}
    st->obs_head = oh + 1 == {P}_OBS_SLOTS ? 0 : oh + 1;
    st->started = 1;
}}

void {name}_applied(const {name}_state *st, {real} u[{P}_M])
{{
    unsigned int i;
    for (i = 0; i < {P}_M; ++i) {{
        u[i] = st->u_in[st->in_head * {P}_M + i];
    }}
}}
"""
