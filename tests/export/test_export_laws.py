"""The C exporter runs every switching law: the boundary-layer law (3.3), Gao's reaching law, Su et al.'s O(T²)
law, Bartoszewicz's law, the implicit sign law and the implicit super-twisting law (its integrator conditioned
under a limit), each as rust/sim/step.rs computes it.

Three ways: the compiled step against ``simulate`` bit for bit (laws × m, p × delays, predictor, limits; open and
closed loop) and in single precision within the exporter's stated bound; the compiled step's controls against a
NumPy transcription of each law's equations (``G B`` solved at every sample) fed the same measurements; and each
law's documented behaviour of ``s`` on an exact model (``s(k+1) = (1 - q Ts) s(k) - epsilon Ts sgn(s(k))`` for
Gao's, ``s(k+1) = s(k) - proj_[-K, K](s(k))`` for the implicit law, ``s(k+1) = 0`` under a constant disturbance
for Su et al.'s, the reference ``s_d`` for Bartoszewicz's, ``s(k+1) = sgn(zeta) rho^2`` and the band reached in
finite time for the super-twisting law) on the numbers the compiled code computes.
"""

from __future__ import annotations

import ctypes
import dataclasses
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pytest

import obdsmc
from obdsmc import export
from numerics import random_loop, user_shapes

CC = shutil.which("cc")
needs_cc = pytest.mark.skipif(CC is None, reason="no C compiler ('cc') on PATH: the generated C cannot be built")
TS = 0.05
STEPS = 2000
#: m inputs with p outputs: every m and every p of {1, 2, 3}
CHANNELS = [(1, 1), (2, 3), (3, 2)]
LAWS = {
    "boundary_layer": {},
    "gao": {"q": 0.3 / TS, "epsilon": 0.02 / TS},
    "su": {},
    "bartoszewicz": {"d_lower": -0.01, "d_upper": 0.02, "reaching_steps": 25},
    "implicit": {},
    "super_twisting": {"k1": 0.3 / TS, "k2": 0.02 / TS**2},
}
#: The controller's options (the unseen input delay is the plant's, passed to the check only).
OPTIONS = {
    "plain": {},
    "late data, limits": {"observer_delay": 1, "u_max": 0.4},
    "predictor, computational and input delays, limits": {"observer_delay": 2, "predictor": True,
                                                           "computation_delay": 1, "input_delay": 1, "u_max": 0.4},
}
CONTROLLER_KEYS = ("observer_delay", "computation_delay", "predictor", "u_max", "xh0")


def controller(law, m, p, seed=0, n=4):
    """A random stable model of ``n`` states, ``m`` inputs and ``p`` outputs, its LQ surface and an observer, under
    ``law``."""
    rng = np.random.default_rng(500 + 10 * m + p + seed)
    A, B, C, _, H = random_loop(rng, n, m, p)
    b, c = user_shapes(B, C)
    model = obdsmc.Model(A, b, c, TS)
    G = obdsmc.lqsmc(model, np.eye(n))
    return obdsmc.Controller(model, G, H if p > 1 else H[:, 0], list(np.linspace(0.15, 0.3, m)) if m > 1 else 0.2,
                             0.5, law=law, **LAWS[law])


def reference(ctl, steps, seed=0):
    """A desired trajectory of the model, ``x_d(k+1) = A x_d(k) + B u_d(k)``, driven by a smooth random input."""
    rng = np.random.default_rng(seed)
    m, n = ctl.model.m, ctl.model.n
    ud = np.cumsum(0.05 * rng.standard_normal((steps, m)), axis=0) * np.exp(-np.arange(steps) / 400.0)[:, None]
    xd = np.zeros((steps + 1, n))
    for k in range(steps):
        xd[k + 1] = ctl.model.A @ xd[k] + ctl.model.B2 @ ud[k]
    return xd


def signals(ctl, steps, seed=0):
    rng = np.random.default_rng(seed + 1)
    m, p = ctl.model.m, ctl.model.p
    w = 0.05 * rng.standard_normal((steps, m))
    v = 0.01 * rng.standard_normal((steps, p))
    return (w if m > 1 else w[:, 0]), (v if p > 1 else v[:, 0])


def export_and_check(ctl, folder, *, scalar="double", steps=STEPS, closed_loop=False, **opts):
    xd = reference(ctl, steps)
    w, v = signals(ctl, steps)
    obdsmc.export_c(ctl, folder, scalar=scalar, **{k: x for k, x in opts.items() if k in CONTROLLER_KEYS})
    check = obdsmc.verify_export(ctl, folder, xd, disturbance=w, noise=v, x0=np.full(ctl.model.n, 0.3),
                                 closed_loop=closed_loop, divergence_bound=1e12, **opts)
    return check, xd, w, v


def run_compiled(folder, y, xd, m, name="obdsmc_ctl"):
    """The compiled step of ``folder`` fed the measurements ``y`` (N, p): its ``u`` and ``s`` (N, m), in double."""
    steps = len(y)
    dptr = ctypes.POINTER(ctypes.c_double)
    y = np.ascontiguousarray(y, dtype=np.float64)
    xd = np.ascontiguousarray(xd[:steps + 1], dtype=np.float64)
    u, s = np.zeros((steps, m)), np.zeros((steps, m))
    with tempfile.TemporaryDirectory() as tmp:
        driver = Path(tmp) / "driver.c"
        driver.write_text(export._driver(name), encoding="utf-8")
        so, _ = export._build(CC, Path(folder), name, Path(folder) / f"{name}.c", driver, Path(tmp))
        run = getattr(so, f"{name}_run_sequence")
        run.argtypes = [ctypes.c_long, dptr, dptr, dptr, dptr]
        run(steps, *(a.ctypes.data_as(dptr) for a in (y, xd, u, s)))
        del so
    return u, s


# ---------------------------------------------------------------------------------------------------------------
# Bit for bit against simulate


@needs_cc
@pytest.mark.parametrize("options", OPTIONS, ids=list(OPTIONS))
@pytest.mark.parametrize("m, p", CHANNELS, ids=[f"m{m}p{p}" for m, p in CHANNELS])
@pytest.mark.parametrize("law", LAWS)
def test_every_law_is_bit_identical_in_double(law, m, p, options, tmp_path):
    ctl = controller(law, m, p)
    check, *_ = export_and_check(ctl, tmp_path, **OPTIONS[options])
    assert check.samples == STEPS and check.scalar == "double", check
    assert check.identical and check.first_mismatch is None and check.max_ulps == 0, check


@needs_cc
@pytest.mark.parametrize("m, p", CHANNELS, ids=[f"m{m}p{p}" for m, p in CHANNELS])
@pytest.mark.parametrize("law", LAWS)
def test_every_law_closing_the_loop_is_bit_identical(law, m, p, tmp_path):
    ctl = controller(law, m, p, seed=1)
    check, *_ = export_and_check(ctl, tmp_path, closed_loop=True, steps=1000, observer_delay=1,
                                 computation_delay=1, predictor=True, u_max=0.4)
    assert check.closed_loop and check.identical, check


@pytest.mark.parametrize("m, p", CHANNELS, ids=[f"m{m}p{p}" for m, p in CHANNELS])
@pytest.mark.parametrize("law", [law for law in LAWS if law != "boundary_layer"])
def test_the_checked_runs_tell_each_law_from_the_boundary_layer_law(law, m, p):
    """Were a law exported as the boundary-layer law, the identity above would fail: on these runs every law's
    controls differ from the boundary-layer law's with the same design, and the limits bind."""
    ctl = controller(law, m, p)
    plain = dataclasses.replace(ctl, law="boundary_layer", **{k: None for k in LAWS[law]})
    xd = reference(ctl, 600)
    w, v = signals(ctl, 600)
    opts = {"disturbance": w, "noise": v, "x0": np.full(ctl.model.n, 0.3), "observer_delay": 1, "u_max": 0.4}
    got, bl = obdsmc.simulate(ctl, xd, **opts), obdsmc.simulate(plain, xd, **opts)
    assert np.max(np.abs(got.u - bl.u)) > 1e-3
    assert np.any(np.abs(got.u) == 0.4)


@needs_cc
@pytest.mark.parametrize("law", [law for law in LAWS if law != "boundary_layer"])
def test_the_source_runs_the_law_and_verify_refuses_another_laws_code(law, tmp_path):
    ctl = controller(law, 2, 3)
    h, c = obdsmc.export_c(ctl, tmp_path)
    header, source = h.read_text(), c.read_text()
    assert f'#define OBDSMC_CTL_LAW "{law}"' in header and f"Switching law {law!r}" in header
    assert "INV_PHI" not in source  # the boundary layer's 1/phi is not read
    assert {"gao": "sgn(s_i)", "su": "st->r[i]", "bartoszewicz": "st->s0[i]", "implicit": "proj_[-K, K]",
            "super_twisting": "st->sigma[i] = si - nu"}[law] in source
    plain = dataclasses.replace(ctl, law="boundary_layer", **{k: None for k in LAWS[law]})
    with pytest.raises(obdsmc.ParameterError, match=rf"path: the code in .* runs law={law!r}; the controller runs "
                                                    r"law='boundary_layer'"):
        obdsmc.verify_export(plain, tmp_path, reference(ctl, 20))


@needs_cc
@pytest.mark.parametrize("m, p", CHANNELS, ids=[f"m{m}p{p}" for m, p in CHANNELS])
def test_the_super_twisting_integrator_is_conditioned_when_any_input_clips(m, p, tmp_path):
    """Under a limit the core conditions every input's integrator and prediction as soon as any input clips (``G B``
    couples the inputs). The checked run clips, for several inputs some but not all at once; code that never
    conditions, or conditions only the inputs that clip, is told apart from ``simulate``'s bits (for one input the
    two rules are one, and that code stays identical)."""
    ctl = controller("super_twisting", m, p)
    opts = OPTIONS["late data, limits"]
    check, xd, w, v = export_and_check(ctl, tmp_path, steps=600, **opts)
    assert check.identical, check
    tr = obdsmc.simulate(ctl, xd, disturbance=w, noise=v, x0=np.full(ctl.model.n, 0.3), **opts)
    clip = np.abs(tr.u.reshape(600, m)) == opts["u_max"]
    assert clip.any()
    if m > 1:
        assert np.any(clip.any(axis=1) & ~clip.all(axis=1))
    source = tmp_path / "obdsmc_ctl.c"
    text = source.read_text()
    cond = "            st->V[i] = vold[i] - pj;\n            st->sigma[i] = st->s[i] - nua;\n"
    assert text.count(cond) == 1 and text.count("if (clipped > 0.0) {") == 1
    never = text.replace("if (clipped > 0.0) {", "if (clipped < 0.0) {")
    own = text.replace(cond, "            if (ua[i] == U_MAX[i] || ua[i] == -U_MAX[i]) {\n    "
                       + cond.replace("\n    ", "\n        ") + "            }\n")
    for mutant, identical in ((never, False), (own, m == 1)):
        source.write_text(mutant)
        got = obdsmc.verify_export(ctl, tmp_path, xd, disturbance=w, noise=v, x0=np.full(ctl.model.n, 0.3),
                                   divergence_bound=1e12, **opts)
        assert got.identical is identical, (m, got)
        if not identical:
            assert got.first_mismatch >= int(np.flatnonzero(clip.any(axis=1))[0]) + 1


def test_the_law_parameters_are_the_cores(tmp_path):
    """The tables of Gao's, Bartoszewicz's and the super-twisting laws hold the scenario's values as the core reads
    them."""
    import re

    gao = controller("gao", 3, 2)
    _, c = obdsmc.export_c(gao, tmp_path)
    text = c.read_text()

    def table(key):
        body = re.search(rf"static const double {key}\[\d+\] = \{{(.*?)\}};", text, re.S).group(1)
        return np.array([float(x) for x in body.replace("\n", " ").split(",")])

    assert np.array_equal(table("QT"), gao.q * TS) and np.array_equal(table("ET"), gao.epsilon * TS)
    bz = controller("bartoszewicz", 1, 1)
    h, c = obdsmc.export_c(bz, tmp_path)
    text = c.read_text()
    assert np.array_equal(table("MID"), [0.5 * (-0.01 + 0.02)])
    assert "#define OBDSMC_CTL_REACHING_STEPS 25ULL" in h.read_text()
    st = controller("super_twisting", 2, 3)
    h, c = obdsmc.export_c(st, tmp_path)
    text = c.read_text()
    assert np.array_equal(table("K1T"), np.broadcast_to(st.k1 * TS, (2,)))
    assert np.array_equal(table("K2T2"), np.broadcast_to(st.k2 * TS**2, (2,)))
    assert "a = k1 Ts = [" in h.read_text() and "b = k2 Ts^2 = [" in h.read_text()


# ---------------------------------------------------------------------------------------------------------------
# The predictor's running sum (observer delays from 4 on)


@needs_cc
@pytest.mark.parametrize("d", [4, 7])
@pytest.mark.parametrize("m, p", CHANNELS, ids=[f"m{m}p{p}" for m, p in CHANNELS])
@pytest.mark.parametrize("law", LAWS)
def test_the_running_predictor_is_bit_identical(law, m, p, d, tmp_path):
    """From ``d = 4`` on the core keeps the predictor's sum running (rust/sim/predictor.rs): the code carries
    ``A^d`` and ``-(A^d B)`` computed as the core computes them, the sum in its state, and the re-anchoring."""
    ctl = controller(law, m, p)
    check, *_ = export_and_check(ctl, tmp_path, steps=600, observer_delay=d, predictor=True, computation_delay=1,
                                 u_max=0.4)
    source = (tmp_path / "obdsmc_ctl.c").read_text()
    assert "static const double AD[" in source and "static const double NEG_ADB[" in source
    assert check.identical, check


@needs_cc
def test_the_beams_running_predictor_is_bit_identical(tmp_path):
    from obdsmc.reproduce import thesis as reproduce

    red = reproduce.section_4_3_case(10).controller
    for d in (4, 6, 13):
        obdsmc.export_c(red, tmp_path, observer_delay=d, predictor=True, u_max=2.0)
        check = obdsmc.verify_export(red, tmp_path, obdsmc.xd_lqr(red.model, 2000), observer_delay=d, predictor=True,
                                     u_max=2.0, noise=0.01)
        assert check.identical, (d, check)


@needs_cc
def test_a_growing_a_to_the_d_keeps_the_direct_sum(tmp_path):
    """Where ``||A^d||_inf`` exceeds the core's bound (1e4) the core, and so the code, sums directly."""
    rng = np.random.default_rng(3)
    A = np.array([[1.2, 0.1], [0.0, 1.1]])
    model = obdsmc.Model(A, [0.0, 1.0], [1.0, 0.0], 0.01)
    ctl = obdsmc.Controller(model, obdsmc.place_g(model, [0.5]), obdsmc.observer_gain(model, [0.2, 0.3]), 0.2, 0.5)
    d = 60
    assert np.abs(np.linalg.matrix_power(A, d)).sum(axis=1).max() > 1e4
    obdsmc.export_c(ctl, tmp_path, observer_delay=d, predictor=True)
    assert "AD[" not in (tmp_path / "obdsmc_ctl.c").read_text()
    check = obdsmc.verify_export(ctl, tmp_path, np.zeros((201, 2)), observer_delay=d, predictor=True,
                                 noise=0.01 * rng.standard_normal(200), divergence_bound=1e300)
    assert check.identical, check


def test_the_fused_multiply_add_of_the_running_sum_is_the_c_librarys():
    """The exporter's ``fma`` (exact rationals, correctly rounded) against the C library's, bit for bit: random
    operands over the exponent range, zeros of both signs, subnormals, cancellations, overflow."""
    import ctypes.util
    import math

    path = ctypes.util.find_library("m")
    if path is None:
        pytest.skip("no C math library to compare with")
    libm = ctypes.CDLL(path)
    libm.fma.restype = ctypes.c_double
    libm.fma.argtypes = [ctypes.c_double] * 3
    rng = np.random.default_rng(11)
    special = [0.0, -0.0, 5e-324, -5e-324, 1e-310, 1.7e308, -1.7e308]
    cases = []
    for _ in range(20000):
        a, b, c = (float(rng.choice(special)) if rng.random() < 0.2 else
                   float(rng.uniform(-1, 1) * 10.0 ** rng.integers(-300, 300)) for _ in range(3))
        cases.append((a, b, c))
        x, y = float(rng.uniform(-2, 2)), float(rng.uniform(-2, 2))
        cases.append((x, y, -(x * y) * (1 + float(rng.choice([0.0, 1.1e-16, -1.1e-16])))))
    for a, b, c in cases:
        got, want = export._fma(a, b, c), libm.fma(a, b, c)
        assert np.float64(got).view(np.int64) == np.float64(want).view(np.int64) or (math.isnan(got) and
                                                                                       math.isnan(want)), (a, b, c)


# ---------------------------------------------------------------------------------------------------------------
# Single precision


@needs_cc
@pytest.mark.parametrize("m, p", CHANNELS, ids=[f"m{m}p{p}" for m, p in CHANNELS])
@pytest.mark.parametrize("law", LAWS)
def test_every_law_in_float_follows_double_within_single_precision(law, m, p, tmp_path):
    """The exporter's bound for single precision, in closed loop. (These random designs are not robust to late
    data: a sample of it puts several laws into a limit cycle on the limits, where float and double part ways as
    two runs of any such loop do; the bound is for a loop that settles, as here.)"""
    ctl = controller(law, m, p)
    steps = 1000
    xd = reference(ctl, steps)
    _, v = signals(ctl, steps)
    obdsmc.export_c(ctl, tmp_path, scalar="float", u_max=1.0)
    check = obdsmc.verify_export(ctl, tmp_path, xd, noise=0.2 * v, x0=np.full(ctl.model.n, 0.3), u_max=1.0,
                                 closed_loop=True)
    assert check.scalar == "float" and not check.identical
    assert 1e-9 < check.max_rel_error < 1e-3, (law, m, p, check.max_rel_error)


# ---------------------------------------------------------------------------------------------------------------
# A NumPy transcription of each law, fed the measurements


def transcribed_controller(ctl, y, xh, u, xd, *, d=0, dc=0, u_max=None):
    """Every sample of the controller from its equations (no predictor), one step at a time from the recorded
    signals (so that the controller's own dynamics, unstable for some designs, cannot amplify the rounding of a
    long run): the observer ``xh(k) = (A - H C) xh(k-1) + B u_c(k-1-d) + H y(k-1-d)`` from the recorded
    ``xh(k-1)``, ``eq = G ((I - A) xh + x_d(k+1) - x_d(k))``, ``s = G (x_d(k) - xh)`` and ``G B u`` solved for
    ``eq + K sat(s / phi)`` (boundary layer), ``eq + q Ts s + epsilon Ts sgn(s)`` (Gao),
    ``eq + s + G B dh`` with ``dh(k) = (G B)^-1 s(k) + r(k-1)``, ``r(k-1) = u(k-1) - (G B)^-1 (eq(k-1) + s(k-1))``
    of the recorded ``u(k-1)`` (Su et al., ``dh(0) = 0``), ``eq + s - s(0) max(k* - k - 1, 0) / k* +
    (d_lower + d_upper) / 2`` (Bartoszewicz), ``eq + clip(s, -K, K)`` (implicit) or ``eq + nu`` with
    ``nu = a sgn(zeta) rho - V(k+1)``, ``zeta = s + V + (s - sigma)``, ``V(k+1) = V - clip(zeta, -b, b)`` and
    ``rho = sqrt(a^2 / 4 + max(|zeta| - b, 0)) - a / 2`` (the quadratic's root in the textbook form, not the
    step's), ``sigma = s - nu``, or where the unclipped ``u`` passes a limit in any input ``nu_a = G B u - eq`` of
    the recorded ``u(k)`` in their place (super-twisting); then the limits. Returns the transcribed ``xh``, ``s``
    and ``u``."""
    model = ctl.model
    A, B, C = model.A, model.B2, model.C2
    n, m, p = model.n, model.m, model.p
    G = np.atleast_2d(ctl.G).reshape(m, n)
    H = np.asarray(ctl.H).reshape(n, p)
    K, phi = np.broadcast_to(ctl.K, (m,)), np.broadcast_to(ctl.phi, (m,))
    GB = G @ B
    xhs, ss, us = [], [], []
    uc = lambda i: u[i - dc] if i - dc >= 0 else np.zeros(m)  # noqa: E731
    s0 = r = None
    V, sigma = np.zeros(m), np.zeros(m)
    for k in range(len(y)):
        xk = xh[k - 1] if k >= 1 else np.zeros(n)
        if k >= 1:
            j = k - 1 - d
            xk = (A - H @ C) @ xk + B @ uc(j) + H @ (y[j] if j >= 0 else np.zeros(p))
        s = G @ (xd[k] - xk)
        eq = G @ ((np.eye(n) - A) @ xk + xd[k + 1] - xd[k])
        if ctl.law == "boundary_layer":
            uk = np.linalg.solve(GB, eq + K * np.clip(s / phi, -1, 1))
        elif ctl.law == "gao":
            uk = np.linalg.solve(GB, eq + ctl.q * TS * s + ctl.epsilon * TS * np.sign(s))
        elif ctl.law == "su":
            a = np.linalg.solve(GB, eq + s)
            uk = a + (np.linalg.solve(GB, s) + r if k >= 1 else 0)
            r = u[k] - a  # the memory of the recorded (limited) u(k)
        elif ctl.law == "bartoszewicz":
            s0 = s.copy() if k == 0 else s0
            kstar = ctl.reaching_steps
            uk = np.linalg.solve(GB, eq + s - s0 * max(kstar - k - 1, 0) / kstar + 0.5 * (ctl.d_lower + ctl.d_upper))
        elif ctl.law == "super_twisting":
            a, b = np.broadcast_to(ctl.k1 * TS, (m,)), np.broadcast_to(ctl.k2 * TS**2, (m,))
            zeta = s + V + (s - sigma if k >= 1 else 0)
            rho = np.sqrt(a * a / 4 + np.maximum(np.abs(zeta) - b, 0)) - a / 2
            V1 = V - np.clip(zeta, -b, b)
            nu = a * np.sign(zeta) * rho - V1
            uk = np.linalg.solve(GB, eq + nu)
            if u_max is not None and np.any(np.abs(uk) > u_max):
                nu = GB @ u[k] - eq  # the applied nu_a of the recorded (limited) u(k)
                V1 = V - np.clip(nu + V, -b, b)
            V, sigma = V1, s - nu
        else:
            uk = np.linalg.solve(GB, eq + np.clip(s, -K, K))
        if u_max is not None:
            uk = np.clip(uk, -u_max, u_max)
        xhs.append(xk)
        ss.append(s)
        us.append(uk)
    return np.array(xhs), np.array(ss), np.array(us)


@needs_cc
@pytest.mark.parametrize("options", [{}, {"d": 1, "dc": 1, "u_max": 0.4}], ids=["plain", "delays, limits"])
@pytest.mark.parametrize("m, p", CHANNELS, ids=[f"m{m}p{p}" for m, p in CHANNELS])
@pytest.mark.parametrize("law", LAWS)
def test_the_compiled_step_follows_a_numpy_transcription_of_its_law(law, m, p, options, tmp_path):
    ctl = controller(law, m, p)
    steps = 400
    xd = reference(ctl, steps)
    w, v = signals(ctl, steps)
    d, dc, u_max = options.get("d", 0), options.get("dc", 0), options.get("u_max")
    opts = {"observer_delay": d, "computation_delay": dc, "u_max": u_max}
    tr = obdsmc.simulate(ctl, xd, disturbance=w, noise=v, x0=np.full(ctl.model.n, 0.3), **opts)
    y = tr.y.reshape(steps, p)
    obdsmc.export_c(ctl, tmp_path, **opts)
    u, s = run_compiled(tmp_path, y, xd, m)
    # the compiled code's u and s are simulate's (whose estimates the transcription starts each sample from)
    assert np.array_equal(u.reshape(tr.u.shape), tr.u) and np.array_equal(s.reshape(tr.s.shape), tr.s)
    xh_t, s_t, u_t = transcribed_controller(ctl, y, tr.xh, u, xd, d=d, dc=dc, u_max=u_max)
    for got, want in ((tr.xh, xh_t), (s, s_t), (u, u_t)):
        scale = max(1.0, float(np.max(np.abs(want))))
        np.testing.assert_allclose(got, want, rtol=1e-11, atol=1e-12 * scale)


# ---------------------------------------------------------------------------------------------------------------
# Each law's documented behaviour of s, on the compiled code's numbers


@needs_cc
@pytest.mark.parametrize("m, p", CHANNELS, ids=[f"m{m}p{p}" for m, p in CHANNELS])
@pytest.mark.parametrize("law", LAWS)
def test_the_compiled_law_makes_s_do_what_the_law_says(law, m, p, tmp_path):
    """On an exact model with an exact initial estimate (``xh(0) = x(0)``, no noise, no limits) the estimate stays
    exact and ``s`` follows the law's own recursion (for Su et al.'s law, under a constant disturbance, ``s``
    settles to 0); the compiled code's ``s`` (bit for bit ``simulate``'s) is checked."""
    ctl = controller(law, m, p)
    n, steps = ctl.model.n, 80
    xd = reference(ctl, steps)
    x0 = np.linspace(0.5, -0.4, n)
    w = np.tile(np.linspace(0.02, 0.04, m), (steps, 1)) if law == "su" else None  # a constant disturbance
    wd = None if w is None else (w if m > 1 else w[:, 0])
    obdsmc.export_c(ctl, tmp_path, xh0=x0)
    check = obdsmc.verify_export(ctl, tmp_path, xd, x0=x0, xh0=x0, disturbance=wd, closed_loop=True)
    assert check.identical, check
    s = obdsmc.simulate(ctl, xd, x0=x0, xh0=x0, disturbance=wd).s.reshape(steps, m)
    scale = max(1.0, float(np.max(np.abs(s))))
    tol = 1e-9 * scale
    K = np.broadcast_to(ctl.K, (m,))
    if law == "boundary_layer":
        want = s[:-1] - K * np.clip(s[:-1] / ctl.phi, -1, 1)
    elif law == "gao":
        want = (1 - ctl.q * TS) * s[:-1] - ctl.epsilon * TS * np.sign(s[:-1])
    elif law == "su":
        # s(k+1) = delta(k) - delta(k-1): under a constant disturbance delta settles (the observer's error does,
        # A - H C being stable) and s with it to 0, after a transient the disturbance causes
        assert np.max(np.abs(s[1:10])) > 1e-3
        s, want = s[-21:], np.zeros((20, m))
    elif law == "bartoszewicz":
        kstar = ctl.reaching_steps
        ks = np.arange(1, steps)
        want = s[0] * (np.maximum(kstar - ks, 0) / kstar)[:, None] - 0.5 * (ctl.d_lower + ctl.d_upper)
    elif law == "super_twisting":
        # on an exact model dh(k-1) = 0, so zeta(k) = s(k) + V(k) and s(k+1) = zeta - proj_[-b, b](zeta)
        # - a sgn(zeta) rho = sgn(zeta) rho^2 (rho^2 + a rho = max(|zeta| - b, 0)); once |zeta| <= b, s is 0 and
        # stays there: the band is reached in finite time
        a, b = np.broadcast_to(ctl.k1 * TS, (m,)), np.broadcast_to(ctl.k2 * TS**2, (m,))
        V, want = np.zeros(m), []
        for k in range(steps - 1):
            zeta = s[k] + V
            rho = np.sqrt(a * a / 4 + np.maximum(np.abs(zeta) - b, 0)) - a / 2
            want.append(np.sign(zeta) * rho**2)
            V = V - np.clip(zeta, -b, b)
        want = np.array(want)
        assert np.max(np.abs(s[0]) / b) > 3  # it starts outside the band
        outside = np.flatnonzero(np.max(np.abs(s), axis=1) > tol)
        assert 1 <= outside[-1] < steps // 2, outside  # from there on s = 0 (to rounding), within 40 samples
    else:
        want = s[:-1] - np.clip(s[:-1], -K, K)
    np.testing.assert_allclose(s[1:], want, rtol=0, atol=tol)


# ---------------------------------------------------------------------------------------------------------------
# Fixed point


@pytest.mark.parametrize("scalar, bound", [("q31", 1e-5), ("q15", 0.3)])
@pytest.mark.parametrize("m, p", CHANNELS, ids=[f"m{m}p{p}" for m, p in CHANNELS])
@pytest.mark.parametrize("law", ["boundary_layer", "gao", "su", "implicit"])
def test_fixed_point_runs_the_laws_of_its_scheme(law, m, p, scalar, bound, tmp_path):
    """Gao's law (``q Ts s + epsilon Ts sgn(s)``), Su et al.'s (two more dot products, the memory ``r`` a signal
    of its own format) and the implicit law (``s`` clamped to ``K`` in the format of ``s``) in fixed point: no
    overflow with the margin, within the bounds of the boundary-layer law's, and the C is the model's integers."""
    ctl = controller(law, m, p)
    steps = 800
    xd = reference(ctl, steps)
    _, v = signals(ctl, steps)
    opts = {"noise": 0.2 * v, "u_max": 1.0, "x0": np.full(ctl.model.n, 0.3)}
    tr = obdsmc.simulate(ctl, xd, **opts)
    h, c = obdsmc.export_c(ctl, tmp_path, scalar=scalar, ranges=tr, u_max=1.0)
    assert f"Switching law {law!r}" in h.read_text()
    check = obdsmc.fixed_point_check(ctl, xd, scalar=scalar, path=tmp_path if CC else None, **opts)
    assert check.overflows == 0 and check.min_headroom >= 4.0
    assert 0 < check.max_rel_error < bound, check
    assert check.c_identical is (True if CC else None)
    if law == "su":
        assert "r (the estimate's memory)" in h.read_text() and "st->r[" in c.read_text()


@pytest.mark.parametrize("law", ["gao", "implicit"])
def test_fixed_point_of_the_laws_on_the_reduced_beam(law, tmp_path):
    from obdsmc.reproduce import thesis as reproduce

    base = reproduce.section_4_3_case(10).controller
    kw = {"q": 0.3 / base.model.Ts, "epsilon": 0.01 / base.model.Ts} if law == "gao" else {}
    ctl = dataclasses.replace(base, law=law, **kw)
    xd = obdsmc.xd_lqr(ctl.model, 500)
    noise = 0.002 * np.random.default_rng(1).standard_normal(500)
    tr = obdsmc.simulate(ctl, xd, noise=noise, observer_delay=1, u_max=2.0)
    obdsmc.export_c(ctl, tmp_path, scalar="q31", ranges=tr, observer_delay=1, u_max=2.0)
    check = obdsmc.fixed_point_check(ctl, xd, scalar="q31", path=tmp_path if CC else None, noise=noise,
                                     observer_delay=1, u_max=2.0)
    assert check.overflows == 0 and 0 < check.max_rel_error < 1e-5 and check.c_identical is (True if CC else None)


@pytest.mark.parametrize("scalar", ["q31", "q15"])
@pytest.mark.parametrize("law", ["bartoszewicz", "super_twisting"])
def test_fixed_point_refuses_the_laws_it_does_not_run_by_name(law, scalar, tmp_path):
    ctl = controller(law, 2, 3)
    xd = reference(ctl, 50)
    tr = obdsmc.simulate(ctl, xd)
    with pytest.raises(obdsmc.ParameterError, match=rf"scalar: fixed point \('{scalar}'\) runs the laws .*not "
                                                    rf"law='{law}': "):
        obdsmc.export_c(ctl, tmp_path, scalar=scalar, ranges=tr)
    with pytest.raises(obdsmc.ParameterError, match=rf"scalar: .*law='{law}'"):
        obdsmc.fixed_point_check(ctl, xd, scalar=scalar)
    assert not any(tmp_path.iterdir())
