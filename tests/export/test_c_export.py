"""The controller exported as C: compiled with the system compiler, it computes the bits ``simulate`` computes.

Every case feeds the compiled step the measurements of a ``simulate`` run (10^4 samples, with noise, a
disturbance, a true plant that is not the design model where the thesis has one, actuator limits that bind) and
requires its controls and sliding variables bit for bit: the thesis's beam designs (Sections 4.2 and 4.3) and a
design of three inputs and two outputs, under each delay placement and their combinations. ``Runtime``, the core's
step fed the same measurements, must agree too.
"""

from __future__ import annotations

import doctest
import re
import shutil

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import obdsmc
from obdsmc import cli, export
from obdsmc.reproduce import thesis as reproduce

CC = shutil.which("cc")
needs_cc = pytest.mark.skipif(CC is None, reason="no C compiler ('cc') on PATH: the generated C cannot be built")
STEPS = 10_000

# The delay placements (and their combinations) of the loop, with the predictor.
PLACEMENTS = {
    "none": {},
    "observer": {"observer_delay": 1},
    "observer+predictor": {"observer_delay": 2, "predictor": True},
    "input (unseen)": {"input_delay": 2},
    "computation": {"computation_delay": 1},
    "all": {"observer_delay": 1, "input_delay": 1, "computation_delay": 2, "predictor": True},
}
CONTROLLER_KEYS = ("observer_delay", "computation_delay", "predictor", "u_max", "xh0")


def _beam_cases():
    """(label, controller, true plant, u_max) of the thesis's beam designs."""
    cases = [(c.key, c.controller, None, 3.0) for c in reproduce.section_4_2_cases(10)]
    red = reproduce.section_4_3_case(10)
    cases.append(("reduced on the beam", red.controller, obdsmc.models.flexible_beam(printed=True), 0.8))
    return cases


def _three_input():
    """A stable plant of five states, three inputs and two outputs with its LQ surface and an observer."""
    rng = np.random.default_rng(7)
    A = np.diag([0.95, 0.9, 0.85, 0.8, 0.7]) + 0.05 * rng.standard_normal((5, 5))
    B = rng.standard_normal((5, 3))
    C = rng.standard_normal((2, 5))
    m = obdsmc.Model(A, B, C, 0.01)
    G = obdsmc.lqsmc(m, np.diag([10.0, 1, 1, 1, 5]))
    H = obdsmc.observer_gain(m, [0.3, 0.35, 0.4, 0.45, 0.5])
    return obdsmc.Controller(m, G, H, [0.2, 0.3, 0.25], [1.0, 0.5, 0.8])


def _controller_options(opts):
    return {k: v for k, v in opts.items() if k in CONTROLLER_KEYS}


def _check(ctl, tmp_path, *, plant=None, scalar="double", name="obdsmc_ctl", steps=STEPS, **opts):
    # A loop that a delay destabilises (a growing limit cycle under the unseen input delay) is compared over all
    # its samples too: the bound only stops a run whose numbers would overflow.
    opts.setdefault("divergence_bound", 1e12)
    xd = obdsmc.xd_lqr(ctl.model, steps, 0.5 if ctl.model.m > 1 else 1.0)
    obdsmc.export_c(ctl, tmp_path, name=name, scalar=scalar, **_controller_options(opts))
    return obdsmc.verify_export(ctl, tmp_path, xd, name=name, plant=plant, **opts), xd


@needs_cc
@pytest.mark.parametrize("placement", PLACEMENTS, ids=list(PLACEMENTS))
@pytest.mark.parametrize("case", _beam_cases(), ids=lambda c: c[0])
def test_beam_designs_are_bit_identical_in_double(case, placement, tmp_path):
    label, ctl, plant, u_max = case
    opts = dict(PLACEMENTS[placement], u_max=u_max, noise=0.002, disturbance=0.05, seed=5,
                xh0=np.full(ctl.model.n, 0.01))
    check, _ = _check(ctl, tmp_path, plant=plant, **opts)
    assert check.samples == STEPS, label
    assert check.identical and check.first_mismatch is None and check.max_abs_error == 0.0 and check.max_ulps == 0
    assert check.scalar == "double" and "-ffp-contract=off" in check.command and "-Werror" in check.command


@needs_cc
@pytest.mark.parametrize("placement", PLACEMENTS, ids=list(PLACEMENTS))
def test_a_three_input_design_is_bit_identical_in_double(placement, tmp_path):
    ctl = _three_input()
    opts = dict(PLACEMENTS[placement], u_max=[0.15, 0.3, 0.2], noise=0.01, disturbance=0.1, seed=2,
                x0=np.full(5, 0.1))
    check, _ = _check(ctl, tmp_path, **opts)
    assert check.samples == STEPS and check.identical, check


@needs_cc
@pytest.mark.parametrize("placement", ["observer+predictor", "all"])
@pytest.mark.parametrize("which", ["beam", "three inputs"])
def test_the_compiled_controller_closing_the_loop_is_bit_identical(which, placement, tmp_path):
    """Closed on the plant (simulated in C with the loop's arithmetic), the compiled step's own controls drive
    the plant: still every bit of ``simulate``, given signals included."""
    if which == "beam":
        case = _beam_cases()[3]
        ctl, plant, u_max = case[1], case[2], case[3]
    else:
        ctl, plant, u_max = _three_input(), None, [0.15, 0.3, 0.2]
    x0 = np.full((plant or ctl.model).n, 0.05)
    check, _ = _check(ctl, tmp_path, plant=plant, closed_loop=True, u_max=u_max, noise=0.002, disturbance=0.05,
                      seed=4, x0=x0, **PLACEMENTS[placement])
    assert check.closed_loop and check.samples == STEPS and check.identical, check
    assert np.array_equal(x0, np.full_like(x0, 0.05))  # the caller's initial state is left alone


@needs_cc
def test_the_limits_bind_in_the_checked_runs(tmp_path):
    """The cases above exercise the saturation and the limits: some samples sit on a limit."""
    ctl = _three_input()
    tr = obdsmc.simulate(ctl, obdsmc.xd_lqr(ctl.model, 2000, 0.5), u_max=[0.15, 0.3, 0.2], noise=0.01,
                         disturbance=0.1, seed=2, x0=np.full(5, 0.1))
    assert np.any(np.abs(tr.u) == [0.15, 0.3, 0.2])
    beam = reproduce.section_4_2_cases(10)[0].controller
    tr = obdsmc.simulate(beam, obdsmc.xd_lqr(beam.model, 2000), u_max=3.0, noise=0.002, disturbance=0.05, seed=5)
    assert np.any(np.abs(tr.u) == 3.0) and np.any(np.abs(tr.s) > beam.phi)


@needs_cc
def test_a_changed_operation_order_is_caught(tmp_path):
    """The check can fail: the same C with one fused multiply-add split into a product and a sum differs."""
    ctl = _three_input()
    _, source = obdsmc.export_c(ctl, tmp_path, observer_delay=1)
    text = source.read_text()
    law = "pre[i] = fma(K[i], zi, gm + (gxd1 - st->gxd[i]));"
    assert law in text
    source.write_text(text.replace(law, "pre[i] = K[i] * zi + (gm + (gxd1 - st->gxd[i]));"))
    check = obdsmc.verify_export(ctl, tmp_path, obdsmc.xd_lqr(ctl.model, 2000, 0.5), observer_delay=1, noise=0.01)
    assert not check.identical and check.first_mismatch is not None and check.max_abs_error > 0


@needs_cc
@pytest.mark.parametrize("case", _beam_cases() + [("three inputs", _three_input(), None, 0.6)], ids=lambda c: c[0])
def test_float_follows_double_within_single_precision(case, tmp_path):
    label, ctl, plant, u_max = case
    check, _ = _check(ctl, tmp_path, plant=plant, scalar="float", steps=500 if ctl.model.m == 1 else 1000,
                      observer_delay=1, u_max=u_max, noise=0.002, seed=1, closed_loop=True)
    assert check.scalar == "float" and check.closed_loop and not check.identical  # it is single precision
    assert 1e-9 < check.max_rel_error < 1e-3, (label, check.max_rel_error)


def test_coefficients_are_the_cores_and_the_literals_read_back(tmp_path):
    """The arrays in the source are the core's prepared coefficients, bit for bit, and those agree with NumPy."""
    ctl = _three_input()
    _, source = obdsmc.export_c(ctl, tmp_path, predictor=True, observer_delay=2, u_max=0.7)
    text = source.read_text()
    sc = export._controller_scenario(ctl, observer_delay=2, computation_delay=0, predictor=True, u_max=0.7,
                                      xh0=None)
    coef = obdsmc._core.controller_coefficients(sc)

    def table(key):
        body = re.search(rf"static const double {key}\[\d+\] = \{{(.*?)\}};", text, re.S).group(1)
        return np.array([float(x) for x in body.replace("\n", " ").split(",")])

    m = ctl.model
    for key, ref in (("F", m.A - ctl.H @ m.C2), ("A", m.A), ("B", m.B2), ("H", ctl.H), ("G", ctl.G),
                     ("GM", ctl.G @ (np.eye(5) - m.A)), ("INV_GB", np.linalg.inv(ctl.G @ m.B2)),
                     ("K", ctl.K), ("INV_PHI", 1 / ctl.phi), ("U_MAX", np.full(3, 0.7))):
        core = coef["u_max"] if key == "U_MAX" else coef[{"INV_GB": "inv_GB", "INV_PHI": "inv_phi"}.get(key, key)]
        got = table(key)
        assert np.array_equal(got.view(np.int64), np.asarray(core, dtype=np.float64).reshape(-1).view(np.int64)), key
        np.testing.assert_allclose(got, np.asarray(ref).reshape(-1), rtol=1e-12, atol=1e-14, err_msg=key)


def test_the_header_states_the_sizes_and_the_assumptions(tmp_path):
    ctl = _three_input()
    h, c = obdsmc.export_c(ctl, tmp_path, name="arm", scalar="float", computation_delay=3)
    header, source = h.read_text(), c.read_text()
    for line in ("#define ARM_N 5", "#define ARM_M 3", "#define ARM_P 2", "#define ARM_COMPUTATION_DELAY 3",
                 "typedef float arm_real;", "void arm_init(arm_state *st);", "-ffp-contract=off"):
        assert line in header, line
    assert "fmaf(" in source and "fma(" not in source.replace("fmaf(", "")
    assert "malloc" not in source and "#error" in source and "__FAST_MATH__" in source
    code = re.sub(r"/\*.*?\*/|^#.*$", "", source, flags=re.S | re.M)
    assert set(re.findall(r"\b([a-z_]+)\s*\(", code)) <= {"fmaf", "defined", "arm_init", "arm_step", "arm_applied",
                                                            "for", "if", "sizeof"}


@pytest.mark.parametrize("kwargs, match", [
    ({"name": "2fast"}, "name: must be a C identifier"),
    ({"name": "a-b"}, "name: must be a C identifier"),
    ({"scalar": "half"}, "scalar: must be one of"),
    ({"observer_delay": -1}, "observer_delay"),
    ({"u_max": [1.0, 2.0]}, "u_max"),
    ({"xh0": [1.0]}, "xh0"),
])
def test_export_refuses_bad_arguments_by_name(kwargs, match, tmp_path):
    ctl = reproduce.section_4_3_case(10).controller
    with pytest.raises(obdsmc.ObdsmcError, match=match):
        obdsmc.export_c(ctl, tmp_path, **kwargs)
    with pytest.raises(obdsmc.ParameterError, match="controller: must be an obdsmc.Controller"):
        obdsmc.export_c("beam", tmp_path)


def test_verify_refuses_what_it_cannot_check(tmp_path):
    red = reproduce.section_4_3_case(10).controller
    xd = obdsmc.xd_lqr(red.model, 20)
    with pytest.raises(obdsmc.ParameterError, match="path: .*obdsmc_ctl.h not found"):
        obdsmc.verify_export(red, tmp_path, xd)
    obdsmc.export_c(_three_input(), tmp_path)
    with pytest.raises(obdsmc.ParameterError, match=r"path: the code in .* has n, m, p = 5, 3, 2; the controller has "
                                                    r"2, 1, 1"):
        obdsmc.verify_export(red, tmp_path, xd)
    obdsmc.export_c(red, tmp_path)
    with pytest.raises(obdsmc.ParameterError, match="compiler: 'no-such-cc-here' is not an executable"):
        obdsmc.verify_export(red, tmp_path, xd, compiler="no-such-cc-here")


@needs_cc
def test_verify_reports_a_compile_error_with_the_compilers_message(tmp_path):
    red = reproduce.section_4_3_case(10).controller
    _, c = obdsmc.export_c(red, tmp_path)
    c.write_text(c.read_text() + "\nstatic int unused_here;\n")
    with pytest.raises(obdsmc.ParameterError, match="(?s)does not compile with .*unused_here"):
        obdsmc.verify_export(red, tmp_path, obdsmc.xd_lqr(red.model, 20))


# ---------------------------------------------------------------------------------------------------------------
# Runtime: the core's step, fed measurements


@pytest.mark.parametrize("placement", PLACEMENTS, ids=list(PLACEMENTS))
@pytest.mark.parametrize("which", ["beam", "three inputs"])
def test_runtime_reproduces_simulate_bit_for_bit(which, placement):
    if which == "beam":
        ctl, plant, u_max = reproduce.section_4_2_cases(10)[2].controller, None, 3.0
    else:
        ctl, plant, u_max = _three_input(), None, [0.15, 0.3, 0.2]
    opts = dict(PLACEMENTS[placement], u_max=u_max, noise=0.005, disturbance=0.05, seed=9,
                xh0=np.full(ctl.model.n, -0.02))
    steps = 1500
    xd = obdsmc.xd_lqr(ctl.model, steps, 0.5 if ctl.model.m > 1 else 1.0)
    tr = obdsmc.simulate(ctl, xd, plant=plant, **opts)
    rt = obdsmc.Runtime(ctl, **_controller_options(opts))
    m = ctl.model.m
    u = np.empty((steps, m))
    s = np.empty((steps, m))
    xh = np.empty((steps, ctl.model.n))
    for k in range(steps):
        u[k] = rt.step(tr.y[k], xd[k], xd[k + 1])
        s[k] = rt.s
        xh[k] = rt.xh
    assert np.array_equal(u.reshape(tr.u.shape).view(np.int64), tr.u.view(np.int64))
    assert np.array_equal(s.reshape(tr.s.shape).view(np.int64), tr.s.view(np.int64))
    assert np.array_equal(xh, tr.xh) and rt.k == steps
    rt.reset()
    assert rt.k == 0 and np.array_equal(rt.xh, np.full(ctl.model.n, -0.02))
    assert np.array_equal(rt.step(tr.y[0], xd[0], xd[1]), tr.u[0])


def test_runtime_checks_its_samples():
    ctl = _three_input()
    rt = obdsmc.Runtime(ctl)
    with pytest.raises(obdsmc.ShapeError, match=r"y: must have 2 value\(s\)"):
        rt.step([0.0, 0.0, 0.0], np.zeros(5), np.zeros(5))
    with pytest.raises(obdsmc.NonFiniteError, match="y:"):
        rt.step([0.0, np.nan], np.zeros(5), np.zeros(5))
    with pytest.raises(obdsmc.ShapeError, match="xd_k1:"):
        rt.step([0.0, 0.0], np.zeros(5), np.zeros(4))
    u = rt.step([0.1, 0.2], np.zeros(5), np.ones(5))
    assert u.shape == (3,) and rt.k == 1
    with pytest.raises(obdsmc.ParameterError, match="xd_k: must be the previous sample's xd_k1"):
        rt.step([0.1, 0.2], np.zeros(5), np.ones(5))
    assert rt.k == 1
    red = obdsmc.Runtime(reproduce.section_4_3_case(10).controller)
    assert isinstance(red.step(0.5, [0.0, 0.0], [0.0, 0.1]), float) and isinstance(red.s, float)
    with pytest.raises(obdsmc.ParameterError, match="controller: must be an obdsmc.Controller"):
        obdsmc.Runtime(object())


@needs_cc
def test_runtime_and_the_c_code_agree(tmp_path):
    ctl = _three_input()
    opts = {"observer_delay": 2, "computation_delay": 1, "predictor": True, "u_max": 0.7}
    check, xd = _check(ctl, tmp_path, steps=300, noise=0.01, **opts)
    assert check.identical
    tr = obdsmc.simulate(ctl, xd, noise=0.01, **opts)
    rt = obdsmc.Runtime(ctl, **opts)
    assert all(np.array_equal(rt.step(tr.y[k], xd[k], xd[k + 1]), tr.u[k]) for k in range(300))


def test_the_module_examples_run():
    result = doctest.testmod(export, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert result.failed == 0 and result.attempted >= 3


def test_the_export_command_example_runs():
    runner = doctest.DocTestRunner(optionflags=doctest.NORMALIZE_WHITESPACE)
    for test in doctest.DocTestFinder().find(cli.run_export_config, "run_export_config", globs={}):
        runner.run(test)
    assert runner.failures == 0 and runner.tries >= 2


@pytest.mark.parametrize("config", ["beam.toml", "two_channels.toml"])
def test_export_from_a_config_writes_and_checks_the_code(config, tmp_path):
    """The function behind ``obdsmc export CONFIG --out DIR``: the example configs' controllers, checked."""
    from importlib.resources import files

    path = files("obdsmc") / "examples" / config
    lines = []
    paths = cli.run_export_config(str(path), tmp_path, echo=lines.append)
    stem = config.removesuffix(".toml")
    assert [p.name for p in paths] == [f"{stem}.h", f"{stem}.c"]
    assert lines[:2] == [f"wrote {p}" for p in paths]
    if CC is None:
        assert lines[2] == "no C compiler (cc) on PATH: not verified"
    else:
        assert re.fullmatch(r"verified +\d+ samples against simulate: bit-identical", lines[2]), lines


def test_export_from_a_config_in_fixed_point(tmp_path):
    from importlib.resources import files

    lines = []
    paths = cli.run_export_config(str(files("obdsmc") / "examples" / "beam.toml"), tmp_path, scalar="q31",
                                       echo=lines.append)
    assert "typedef int32_t beam_real;" in paths[0].read_text()
    assert re.fullmatch(r"fixed point    q31: worst relative error of u \S+ in closed loop, 0 overflow\(s\), "
                        r"smallest headroom \S+; C = model: " + ("True" if CC else r"not compiled \(no cc on PATH\)"),
                        lines[2]), lines


def test_export_from_a_bad_config_names_the_key(tmp_path):
    from obdsmc.cli import ConfigError

    bad = tmp_path / "bad.toml"
    bad.write_text("[model]\nbuiltin = 'flexible_beam'\n[design]\nK = 0.25\nphi = 1.0\n[observer]\n"
                   "poles = [0.5, 0.5, 0.5, 0.5]\n[simulation]\nsteps = 10\n")
    with pytest.raises(ConfigError, match=r"\[design\].*missing key"):
        cli.run_export_config(bad, tmp_path / "out")
    assert not (tmp_path / "out").exists()


# ---------------------------------------------------------------------------------------------------------------
# Random systems


def _random_controller(seed, n, m, p):
    """A random stable model of ``n`` states, ``m`` inputs, ``p`` outputs with a surface of nonsingular ``G B``
    and a random observer gain (the controller need not be a good one: the identity holds for any)."""
    rng = np.random.default_rng(seed)
    A = 0.9 * np.eye(n) + 0.1 * rng.standard_normal((n, n)) / np.sqrt(n)
    B = rng.standard_normal((n, m))
    C = rng.standard_normal((p, n))
    G = rng.standard_normal((m, n)) + 2 * B.T
    H = 0.2 * rng.standard_normal((n, p))
    model = obdsmc.Model(A, B if m > 1 else B[:, 0], C if p > 1 else C[0], 0.01)
    return obdsmc.Controller(model, G if m > 1 else G[0], H if p > 1 else H[:, 0], list(rng.uniform(0.05, 0.4, m)),
                             list(rng.uniform(0.3, 2.0, m)))


_systems = st.tuples(st.integers(0, 2**32 - 1), st.integers(1, 6), st.integers(1, 3), st.integers(1, 3),
                     st.integers(0, 3), st.integers(0, 2), st.integers(0, 2), st.booleans(), st.booleans())


@needs_cc
@settings(max_examples=12, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(system=_systems)
def test_random_systems_are_bit_identical_in_c_and_in_runtime(system, tmp_path_factory):
    seed, n, m, p, d, d_in, d_c, predictor, limited = system
    m = min(m, n)
    ctl = _random_controller(seed, n, m, p)
    rng = np.random.default_rng(seed + 1)
    steps = 400
    # A trajectory of the model (x_d(k+1) = A x_d(k) + B u_d(k)), driven by a random input.
    xd = np.zeros((steps + 1, n))
    ud = 0.2 * rng.standard_normal((steps, m))
    for k in range(steps):
        xd[k + 1] = ctl.model.A @ xd[k] + ctl.model.B2 @ ud[k]
    opts = dict(observer_delay=d, computation_delay=d_c, predictor=predictor, u_max=0.5 if limited else None)
    out = tmp_path_factory.mktemp("random")
    obdsmc.export_c(ctl, out, **opts)
    noise = 0.01 * rng.standard_normal((steps, p)) if p > 1 else 0.01 * rng.standard_normal(steps)
    x0 = rng.standard_normal(n)
    check = obdsmc.verify_export(ctl, out, xd, input_delay=d_in, noise=noise, x0=x0, divergence_bound=1e100, **opts)
    assert check.identical, (system, check)
    tr = obdsmc.simulate(ctl, xd, input_delay=d_in, noise=noise, x0=x0, divergence_bound=1e100, **opts)
    rt = obdsmc.Runtime(ctl, **opts)
    u = np.array([rt.step(tr.y[k], xd[k], xd[k + 1]) for k in range(len(tr.t))])
    assert np.array_equal(u.reshape(tr.u.shape).view(np.int64), tr.u.view(np.int64)), system


# ---------------------------------------------------------------------------------------------------------------
# Fixed point


def _fixed_case(ctl, plant, u_max, scalar, tmp_path, steps=500, **extra):
    """Export in fixed point scaled on a run, then check it closing the loop (and the C, with a compiler)."""
    xd = obdsmc.xd_lqr(ctl.model, steps, 0.5 if ctl.model.m > 1 else 1.0)
    opts = {"observer_delay": 1, "u_max": u_max, **extra}
    rng = np.random.default_rng(1)
    p = ctl.model.p
    noise = 0.002 * rng.standard_normal((steps, p)) if p > 1 else 0.002 * rng.standard_normal(steps)
    tr = obdsmc.simulate(ctl, xd, plant=plant, noise=noise, **opts)
    ctl_opts = _controller_options(opts)
    obdsmc.export_c(ctl, tmp_path, scalar=scalar, ranges=tr, **ctl_opts)
    return obdsmc.fixed_point_check(ctl, xd, scalar=scalar, path=tmp_path if CC else None, plant=plant,
                                    noise=noise, **opts)


@pytest.mark.parametrize("scalar, bound", [("q31", 1e-5), ("q15", 0.3)])
@pytest.mark.parametrize("case", _beam_cases() + [("three inputs", _three_input(), None, [0.15, 0.3, 0.2])],
                         ids=lambda c: c[0] if isinstance(c, tuple) else c)
def test_fixed_point_is_overflow_free_with_its_margin_and_the_c_is_its_model(case, scalar, bound, tmp_path):
    label, ctl, plant, u_max = case
    check = _fixed_case(ctl, plant, u_max, scalar, tmp_path)
    assert check.overflows == 0 and check.min_headroom >= 4.0, label
    assert 0 < check.max_rel_error < bound, (label, check.max_rel_error)
    assert check.c_identical is (True if CC else None)


def test_fixed_point_with_the_predictor_and_a_computational_delay(tmp_path):
    ctl = _three_input()
    check = _fixed_case(ctl, None, [0.15, 0.3, 0.2], "q31", tmp_path, steps=800, observer_delay=2, predictor=True,
                        computation_delay=1)
    assert check.overflows == 0 and check.max_rel_error < 1e-5 and check.c_identical is (True if CC else None)


def test_fixed_point_arithmetic_matches_exact_rationals():
    """The model's shifts and saturations against fractions.Fraction: rounding half up, saturation at 64 bits."""
    from fractions import Fraction

    from obdsmc import _fixed

    rng = np.random.default_rng(3)
    for _ in range(2000):
        a = int(rng.integers(-(2**62), 2**62)) * int(rng.choice([1, 2]))
        s = int(rng.integers(-70, 70))
        exact = Fraction(a) / Fraction(2) ** s
        want = int((exact + Fraction(1, 2)).__floor__())
        want = max(_fixed.I64_MIN, min(_fixed.I64_MAX, want))
        got = _fixed.qshr(a, s)
        if s > 0 and a > _fixed.I64_MAX - (1 << (s - 1)):  # the rounding increment itself saturates
            want = _fixed.I64_MAX >> s
        assert got == want, (a, s)
    for c in (0.3, -1.7e-5, 123.25, -0.999999, 2.0**-40):
        for word in (16, 32):
            q, f = _fixed.coefficient(c, word)
            assert abs(q) <= 2 ** (word - 1) - 1 and abs(q) >= 2 ** (word - 2)
            assert abs(q * 2.0**-f - c) <= 2.0 ** -(f + 1) * 1.0000001


def test_fixed_point_export_needs_its_ranges(tmp_path):
    ctl = reproduce.section_4_3_case(10).controller
    with pytest.raises(obdsmc.ParameterError, match="ranges: fixed point .* needs a Trajectory"):
        obdsmc.export_c(ctl, tmp_path, scalar="q31")
    tr = obdsmc.simulate(ctl, obdsmc.xd_lqr(ctl.model, 50))
    with pytest.raises(obdsmc.ParameterError, match="margin: the headroom must be at least 1"):
        obdsmc.export_c(ctl, tmp_path, scalar="q15", ranges=tr, margin=0.5)
    h, _ = obdsmc.export_c(ctl, tmp_path, scalar="q15", ranges=tr)
    text = h.read_text()
    assert "typedef int16_t obdsmc_ctl_real;" in text and "headroom" in text and "#define OBDSMC_CTL_U_FRAC_0" in text
    with pytest.raises(obdsmc.ParameterError, match="is fixed point .*fixed_point_check"):
        obdsmc.verify_export(ctl, tmp_path, obdsmc.xd_lqr(ctl.model, 50))
    with pytest.raises(obdsmc.ParameterError, match="scalar: must be one of"):
        obdsmc.fixed_point_check(ctl, obdsmc.xd_lqr(ctl.model, 50), scalar="q7")


def test_the_export_command_writes_checked_code_and_refuses_a_bad_config(tmp_path, capsys):
    from importlib.resources import files

    config = str(files("obdsmc") / "examples" / "beam.toml")
    assert cli.main(["export", config, "--out", str(tmp_path / "ctl")]) == 0
    out = capsys.readouterr().out
    assert (tmp_path / "ctl" / "beam.h").is_file() and (tmp_path / "ctl" / "beam.c").is_file()
    if shutil.which("cc"):
        assert "bit-identical" in out
    bad = tmp_path / "bad.toml"
    bad.write_text("[design]\nmethod = 'nope'\n", encoding="utf-8")
    assert cli.main(["export", str(bad), "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"obdsmc export: {bad}:") and "\n" == err[-1] and err.count("\n") == 1
