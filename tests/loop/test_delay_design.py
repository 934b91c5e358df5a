"""Designs that see a known delay (``obdsmc.delay``) and the delay part of ``obdsmc reproduce``.

Checked three ways: the thesis's beam (Chapter 4 designs fail at one or two samples of plant-input delay, the
same weights on the augmented model hold 1 ... 10), independent constructions (the transfer function of the
augmented model is z^-d times the model's, computed with NumPy; the loop against the 4-state plant with
``input_delay = d`` is the loop against the augmented model itself), and properties on random systems.
"""

from __future__ import annotations

import csv

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import obdsmc
from obdsmc import models

from thesis_designs import BEAM_OBSERVER_POLES


def tf(A, B, C, z):
    return C @ np.linalg.solve(z * np.eye(A.shape[0]) - A, B)


@settings(max_examples=40, deadline=None)
@given(n=st.integers(1, 5), dl=st.integers(0, 6), seed=st.integers(0, 2**32 - 1))
def test_the_augmented_model_is_z_to_the_minus_d_times_the_model(n, dl, seed):
    rng = np.random.default_rng(seed)
    m = obdsmc.Model(rng.standard_normal((n, n)) / np.sqrt(n), rng.standard_normal(n), rng.standard_normal(n), 0.1)
    ma = obdsmc.with_input_delay(m, dl)
    assert ma.n == n + dl and ma.Ts == m.Ts
    for z in (1.7 + 0.3j, -2.1 + 1j, 3.0):
        np.testing.assert_allclose(tf(ma.A, ma.B, ma.C, z), z ** (-dl) * tf(m.A, m.B, m.C, z), rtol=1e-9)
    # and in the time domain: the augmented model's output is the model's, driven by u(k - d)
    u = rng.standard_normal(30)
    x, xa, y, ya = np.zeros(n), np.zeros(n + dl), [], []
    for k in range(30):
        y.append(m.C @ x)
        ya.append(ma.C @ xa)
        x = m.A @ x + m.B * (u[k - dl] if k >= dl else 0.0)
        xa = ma.A @ xa + ma.B * u[k]
    np.testing.assert_allclose(ya, y, atol=1e-9 * max(1.0, np.abs(y).max()))


def test_delayed_xd_is_a_trajectory_of_the_augmented_model():
    m = models.flexible_beam()
    xd = obdsmc.xd_lqr(m, 120)
    ud = (xd[1:] - xd[:-1] @ m.A.T) @ m.B / (m.B @ m.B)
    for dl in (0, 1, 4):
        xa = obdsmc.delayed_xd(m, xd, dl)
        ma = obdsmc.with_input_delay(m, dl)
        assert obdsmc.reference_residual(ma, xa).max() < 1e-12
        np.testing.assert_array_equal(xa[dl:, :4], xd[:len(xd) - dl])
        assert np.all(xa[:dl, :4] == 0) and np.all(xa[0] == 0)
        for i in range(dl):  # the delay line holds u_d(k - d + i)
            np.testing.assert_allclose(xa[dl - i + 5:, 4 + i], ud[5:len(xd) - (dl - i)], atol=1e-12)


def _thesis(m, H):
    return {
        "manual": (obdsmc.Controller(m, obdsmc.place_g(m.A, m.B, [0.5, 0.6, 0.7]), H, 0.3, 1.0),
                   dict(poles=[0.5, 0.6, 0.7], K=0.3)),
        "lq_identity": (obdsmc.Controller(m, obdsmc.lqsmc(m.A, m.B, np.eye(4)), H, 0.25, 1.0),
                        dict(Q=np.eye(4), K=0.25)),
        "lq_diag": (obdsmc.Controller(m, obdsmc.lqsmc(m.A, m.B, np.diag([7000.0, 250, 1, 1])), H, 0.25, 1.0),
                    dict(Q=[7000.0, 250, 1, 1], K=0.25)),
    }


@pytest.mark.parametrize("key", ["manual", "lq_identity", "lq_diag"])
def test_on_the_beam_the_compensated_designs_hold_every_delay_where_the_thesis_designs_fail(key):
    m = models.flexible_beam()
    H = obdsmc.observer_gain(m.A, m.C, BEAM_OBSERVER_POLES)
    thesis, kw = _thesis(m, H)[key]
    # the thesis's design fails at one or two samples of plant-input delay, seen or unseen
    first = min(dl for dl in (1, 2) if not (obdsmc.stability(thesis, input_delay=dl).stable
                                             and obdsmc.stability(thesis, computation_delay=dl).stable))
    assert first <= 2
    xd = obdsmc.xd_lqr(m, 500)
    for dl in range(1, 11):
        c = obdsmc.input_delay_design(m, dl, observer_poles=BEAM_OBSERVER_POLES, **kw)
        s = obdsmc.stability(c, plant=m, input_delay=dl)
        assert s.rho < 1
        xa = obdsmc.delayed_xd(m, xd, dl)
        exact = obdsmc.simulate(c, xa, plant=m, input_delay=dl)
        assert np.abs(exact.y - exact.y_desired).max() < 1e-6  # the delayed desired output, to round-off
        tr = obdsmc.simulate(c, xa, plant=m, input_delay=dl, x0=[0.05, 0, 0, 0])
        assert not tr.diverged  # bounded with 5 cm the observer does not know (slowly: the observer is slow)


def test_the_true_delayed_plant_is_the_augmented_model():
    """The compensated controller against the 4-state beam with ``input_delay = d`` runs the same loop as against
    its own augmented design model: same signals (to rounding) and the same loop spectrum."""
    m = models.flexible_beam()
    xd = obdsmc.xd_lqr(m, 300)
    for dl, kw in ((1, dict(Q=[7000.0, 250, 1, 1], K=0.25)), (4, dict(poles=[0.5, 0.6, 0.7], K=0.3))):
        c = obdsmc.input_delay_design(m, dl, observer_poles=BEAM_OBSERVER_POLES, **kw)
        xa = obdsmc.delayed_xd(m, xd, dl)
        x0 = np.array([0.05, 0.01, 0, 0])
        t1 = obdsmc.simulate(c, xa, plant=m, input_delay=dl, x0=x0)
        t2 = obdsmc.simulate(c, xa, x0=np.concatenate([x0, np.zeros(dl)]))
        np.testing.assert_allclose(t1.u, t2.u, rtol=0, atol=1e-8 * np.abs(t2.u).max())
        np.testing.assert_allclose(t1.y, t2.y, rtol=0, atol=1e-8 * np.abs(t2.y).max())
        e1 = obdsmc.stability(c, plant=m, input_delay=dl).eigenvalues
        e2 = obdsmc.stability(c).eigenvalues
        # the deadbeat poles at 0 form Jordan blocks, computed only to about eps^(1/block); compare the others
        e1 = e1[np.abs(e1) > 0.05]
        e2 = e2[np.abs(e2) > 0.05]
        assert len(e1) == len(e2)
        assert all(np.min(np.abs(e2 - z)) < 1e-6 for z in e1)


def test_the_augmented_surface_places_the_given_poles():
    m = models.flexible_beam()
    c = obdsmc.input_delay_design(m, 3, poles=[0.5, 0.6, 0.7], observer_poles=BEAM_OBSERVER_POLES, K=0.3,
                                  delay_poles=0.2)
    # a triple eigenvalue is computed only to about eps^(1/3): compare characteristic polynomials
    np.testing.assert_allclose(np.poly(c.equivalent_matrix()), np.poly([0.2, 0.2, 0.2, 0.5, 0.6, 0.7, 0.7]),
                               atol=1e-9)
    F = c.model.A - np.outer(c.H, c.model.C)
    np.testing.assert_allclose(np.poly(F), np.real(np.poly(BEAM_OBSERVER_POLES + [0.2, 0.2, 0.2])), atol=1e-9)


def test_random_systems_the_compensated_loop_matches_the_augmented_one():
    rng = np.random.default_rng(44)
    for n in (2, 3, 4):
        for dl in (1, 3):
            m = obdsmc.Model(0.9 * rng.standard_normal((n, n)) / np.sqrt(n), rng.standard_normal(n),
                             rng.standard_normal(n), 0.1)
            c = obdsmc.input_delay_design(m, dl, Q=np.ones(n), observer_poles=np.linspace(0.1, 0.5, n), K=0.2)
            r1 = obdsmc.stability(c, plant=m, input_delay=dl).rho
            r2 = obdsmc.stability(c).rho
            assert r1 == pytest.approx(r2, rel=1e-7)
            # the compensated loop has the nominal spectrum: A_eq and the observer (Theorem 1 on the augmented model)
            want = max(np.abs(np.linalg.eigvals(c.equivalent_matrix())).max(),
                       np.abs(c.observer_eigenvalues()).max())
            assert r1 == pytest.approx(want, rel=1e-6)


def test_input_delay_design_argument_errors():
    m = models.flexible_beam()
    with pytest.raises(obdsmc.ParameterError, match="Q, poles"):
        obdsmc.input_delay_design(m, 1, observer_poles=BEAM_OBSERVER_POLES, K=0.25)
    with pytest.raises(obdsmc.ParameterError, match="Q, poles"):
        obdsmc.input_delay_design(m, 1, Q=np.eye(4), poles=[0.5, 0.6, 0.7], observer_poles=BEAM_OBSERVER_POLES,
                                  K=0.25)
    with pytest.raises(obdsmc.ShapeError, match="Q"):
        obdsmc.input_delay_design(m, 1, Q=np.eye(3), observer_poles=BEAM_OBSERVER_POLES, K=0.25)
    with pytest.raises(obdsmc.ParameterError, match="delay"):
        obdsmc.with_input_delay(m, -1)
    with pytest.raises(obdsmc.ParameterError, match="delay_weight"):
        obdsmc.input_delay_design(m, 1, Q=np.eye(4), observer_poles=BEAM_OBSERVER_POLES, K=0.25, delay_weight=0)
    with pytest.raises(obdsmc.ShapeError, match="xd"):
        obdsmc.delayed_xd(m, np.zeros((5, 3)), 1)


def test_xd_lq_without_a_weight_is_xd_lqr_and_with_one_damps_the_mode():
    m = models.flexible_beam()
    base = obdsmc.xd_lqr(m, 400)
    np.testing.assert_allclose(obdsmc.xd_lq(m, 400, np.zeros((4, 4))), base, atol=1e-9 * np.abs(base).max())
    damped = obdsmc.xd_lq(m, 400, np.diag([0.0, 0, 1, 1]))
    y = damped @ m.C
    settled = (np.flatnonzero(np.abs(y - 1) > 0.02)[-1] + 1) * m.Ts
    assert settled == pytest.approx(1.0, abs=0.021)
    assert np.abs(damped[200:, 2:]).max() < 1e-3 * np.abs(base[200:, 2:]).max()
    assert obdsmc.reference_residual(m, damped).max() < 1e-12
    with pytest.raises(obdsmc.ShapeError, match="Q"):
        obdsmc.xd_lq(m, 10, np.eye(3))


def test_reproduce_delay_writes_its_tables(tmp_path):
    from obdsmc.reproduce.delay import reproduce_delay

    (tmp_path / "results.md").write_text("# results\n", encoding="utf-8")
    written = reproduce_delay(tmp_path, echo=lambda s: None)
    names = {p.name for p in written}
    assert names == {"delay.md", "delay.csv", "fig_delay_design.png", "fig_observer_cost.png"}
    text = (tmp_path / "delay.md").read_text(encoding="utf-8")
    for opt in ("observer_delay", "input_delay", "computation_delay"):
        assert f"`{opt}`" in text
    res = (tmp_path / "results.md").read_text(encoding="utf-8")
    assert res.startswith("# results\n")
    for heading in ("An initial estimation error", "Which manual poles", "two readings of the printed Φ[1,3]",
                    "The Xd-generator and the flexible mode"):
        assert heading in res
    with (tmp_path / "delay.csv").open(encoding="utf-8", newline="") as f:
        rows = list(csv.DictReader(f))
    # sampled rows are what the analysis computes now
    m = models.flexible_beam()
    H = obdsmc.observer_gain(m.A, m.C, BEAM_OBSERVER_POLES)
    thesis = _thesis(m, H)
    checked = 0
    for r in rows:
        if r["study"] == "placement":
            c = thesis[r["design"]][0]
            want = obdsmc.stability(c, **{r["placement"]: int(r["delay"])}).rho
            assert float(r["rho"]) == pytest.approx(want, rel=1e-9)
            checked += 1
    assert checked == 18


def test_robust_with_observers_is_the_best_of_its_searches():
    m = models.flexible_beam()
    sets = [BEAM_OBSERVER_POLES, [0.9, 0.92, 0.94, 0.96], [0.5, 0.6, 0.7, 0.8]]
    kw = dict(input_delay=2, samples=100, rounds=2, seed=4)
    best, i, every = obdsmc.robust_with_observers(m, sets, search=kw)
    alone = [obdsmc.robust_lqsmc(m, obdsmc.observer_gain(m.A, m.C, p), **kw).rho for p in sets]
    assert [r.rho for r in every] == alone
    assert best.rho == min(alone) and i == alone.index(min(alone))
    np.testing.assert_allclose(np.sort_complex(best.controller.observer_eigenvalues()),
                               np.sort_complex(np.array(sets[i], dtype=complex)), atol=1e-6)
    with pytest.raises(obdsmc.ParameterError, match="family"):
        obdsmc.robust_with_observers(m, sets, family="kalman")
    with pytest.raises(obdsmc.ParameterError, match="observer_poles"):
        obdsmc.robust_with_observers(m, [])


def _nonzero_spectrum(s):
    ev = s.eigenvalues
    return ev[np.abs(ev) > 1e-3]  # zero eigenvalues form Jordan blocks, computed to about eps^(1/block)


@pytest.mark.parametrize("seed", range(6))
def test_on_an_exact_model_late_observer_data_and_a_seen_input_delay_share_the_spectrum(seed):
    """The delay.md sentence: both loops have eig(A - HC) plus the estimate's own loop with u(k - d), whatever H."""
    rng = np.random.default_rng(seed)
    n, dl = 2 + seed % 3, 1 + seed % 3
    m = obdsmc.Model(0.9 * rng.standard_normal((n, n)) / np.sqrt(n), rng.standard_normal(n),
                     rng.standard_normal(n), 0.1)
    G = obdsmc.lqsmc(m.A, m.B, np.eye(n))
    spectra = []
    for poles in (np.linspace(0.1, 0.5, n), np.linspace(-0.6, 0.2, n)):
        c = obdsmc.Controller(m, G, obdsmc.observer_gain(m.A, m.C, poles), 0.3, 1.0)
        late = _nonzero_spectrum(obdsmc.stability(c, observer_delay=dl))
        seen = _nonzero_spectrum(obdsmc.stability(c, computation_delay=dl))
        assert len(late) == len(seen)
        assert all(np.min(np.abs(seen - z)) < 1e-6 for z in late)
        F = np.linalg.eigvals(m.A - np.outer(c.H, m.C))
        assert all(np.min(np.abs(late - z)) < 1e-6 for z in F[np.abs(F) > 1e-3])
        spectra.append(np.array([z for z in late if np.min(np.abs(F - z)) > 1e-6]))
    # the part outside eig(A - HC) does not depend on the observer
    a, b = spectra
    assert len(a) == len(b) and all(np.min(np.abs(b - z)) < 1e-6 for z in a)


def test_both_readings_of_the_printed_phi13():
    ocr = models.flexible_beam(printed=True)
    four = models.flexible_beam(printed=True, reading="four-decimals")
    assert ocr.A[1, 3] == 0.00005 and four.A[1, 3] == 0.0005
    diff = four.A - ocr.A
    diff[1, 3] = 0
    assert not diff.any()
    # the four-decimal reading is the exact entry rounded like the others
    assert round(models.flexible_beam().A[1, 3], 4) == 0.0005
    with pytest.raises(obdsmc.ParameterError, match="reading"):
        models.flexible_beam(reading="four-decimals")
    with pytest.raises(obdsmc.ParameterError, match="reading"):
        models.flexible_beam(printed=True, reading="five")


def test_observer_sweep_stacks_one_sweep_per_observer():
    m = models.flexible_beam()
    sets = [BEAM_OBSERVER_POLES, [0.9, 0.92, 0.94, 0.96]]
    ctl = obdsmc.Controller(m, obdsmc.lqsmc(m.A, m.B, np.eye(4)), obdsmc.observer_gain(m.A, m.C, sets[0]), 0.25,
                            1.0)
    xd = obdsmc.xd_lqr(m, 150)
    opts = dict(x0=[0.05, 0, 0, 0], computation_delay=1, metrics=["ise", "max_abs_u"])
    res = obdsmc.observer_sweep(ctl, xd, sets, grid={"K": [0.1, 0.25, 0.4]}, options=opts)
    assert res.dims == ("observer", "K") and res.metrics["ise"].shape == (2, 3)
    for i, p in enumerate(sets):
        H = obdsmc.observer_gain(m.A, m.C, p)
        np.testing.assert_array_equal(res.gains[i], H)
        for j, K in enumerate([0.1, 0.25, 0.4]):
            tr = obdsmc.simulate(obdsmc.Controller(m, ctl.G, H, K, 1.0), xd, x0=[0.05, 0, 0, 0], computation_delay=1)
            assert res.metrics["ise"][i, j] == obdsmc.metrics(tr, "ise")["ise"]
            assert res.diverged[i, j] == tr.diverged
    with pytest.raises(obdsmc.ParameterError, match="observer_poles"):
        obdsmc.observer_sweep(ctl, xd, [], grid={})
    with pytest.raises(obdsmc.ParameterError, match="options"):
        obdsmc.observer_sweep(ctl, xd, sets, grid={}, options=[1])


# ------------------------------------------------------------------------------------------------------------
# Review additions: limits, argument names, and the Φ[1,3] verdict
# ------------------------------------------------------------------------------------------------------------


def test_the_augmented_delay_is_bounded_and_named():
    """Regression (fixed): ``with_input_delay(m, 100000)`` (a delay ``v.delay`` accepts) tried to allocate a dense
    100004 x 100004 matrix (74.5 GiB) and ``input_delay_design(m, 3000, ...)`` ran for many minutes; both are
    refused at once, naming ``delay``. The limit itself (2000) is accepted."""
    m = models.flexible_beam()
    assert obdsmc.with_input_delay(m, 2000).n == 2004
    for bad in (2001, 100_000):
        with pytest.raises(obdsmc.ParameterError, match="^delay: .*2000"):
            obdsmc.with_input_delay(m, bad)
        with pytest.raises(obdsmc.ParameterError, match="^delay: .*2000"):
            obdsmc.delayed_xd(m, obdsmc.xd_lqr(m, 10), bad)
        with pytest.raises(obdsmc.ParameterError, match="^delay: .*2000"):
            obdsmc.input_delay_design(m, bad, Q=np.eye(4), observer_poles=BEAM_OBSERVER_POLES, K=0.25)


def test_input_delay_design_counts_the_models_poles():
    """Regression (fixed): three observer poles for the 4-state beam were reported as "poles: observer_gain needs
    n = 6 poles ..., got 5" (the augmented count, and the wrong argument)."""
    m = models.flexible_beam()
    with pytest.raises(obdsmc.PoleError, match="^observer_poles: .*n = 4.*got 3"):
        obdsmc.input_delay_design(m, 2, Q=np.eye(4), observer_poles=BEAM_OBSERVER_POLES[:3], K=0.25)
    with pytest.raises(obdsmc.PoleError, match="^poles: .*n - 1 = 3.*got 2"):
        obdsmc.input_delay_design(m, 2, poles=[0.5, 0.6], observer_poles=BEAM_OBSERVER_POLES, K=0.25)
    with pytest.raises(obdsmc.ShapeError, match="^Q"):
        obdsmc.input_delay_design(m, 2, Q="diag", observer_poles=BEAM_OBSERVER_POLES, K=0.25)
    with pytest.raises(obdsmc.ShapeError, match="^observer_poles"):
        obdsmc.input_delay_design(m, 2, Q=np.eye(4), observer_poles="fast", K=0.25)


def test_delayed_xd_refuses_non_finite_desired_states():
    m = models.flexible_beam()
    xd = obdsmc.xd_lqr(m, 20)
    xd[7, 2] = np.nan
    with pytest.raises(obdsmc.NonFiniteError, match=r"^xd: entry \(7, 2\)"):
        obdsmc.delayed_xd(m, xd, 2)


def test_observer_searches_name_bad_observer_sets_and_clashing_keywords():
    m = models.flexible_beam()
    for bad in (5, "0.9", None):
        with pytest.raises(obdsmc.ParameterError, match="^observer_poles"):
            obdsmc.robust_with_observers(m, bad)
    with pytest.raises(obdsmc.ParameterError, match="^search: H"):
        obdsmc.robust_with_observers(m, [BEAM_OBSERVER_POLES], search={"H": np.ones(4), "samples": 1})
    ctl = obdsmc.Controller(m, obdsmc.lqsmc(m.A, m.B, np.eye(4)), obdsmc.observer_gain(m.A, m.C, BEAM_OBSERVER_POLES),
                            0.25, 1.0)
    with pytest.raises(obdsmc.ParameterError, match="^observer_poles"):
        obdsmc.observer_sweep(ctl, obdsmc.xd_lqr(m, 20), 5, grid={})


def test_the_vibration_verdict_reads_the_trend_not_the_divergence_flag():
    """Regression (fixed): results.md said of the no-delay Φ[1,3] runs "with 0.00005 the vibration ends at an
    envelope of 0.155, with 0.0005 it diverges ...; the conclusion depends on the reading", while the same
    vibration grows ×1.044 per second with 0.00005 (results.md's Section 4.3.4 table): it grows on both readings.
    The verdict classes each run by its envelope's trend."""
    from types import SimpleNamespace

    from obdsmc.reproduce.delay import _vibration_class

    ok = SimpleNamespace(diverged=False, diverged_at=None)
    t = np.arange(100.0)
    assert _vibration_class(list(0.004 * 1.044 ** t), ok)[0] == "grows"
    assert _vibration_class(list(0.07 * 0.7 ** t), ok)[0] == "decays"
    assert _vibration_class(list(np.r_[0.07 * 0.5 ** t[:50], np.full(50, 2.66e-15)]), ok)[0] == "decays"
    assert _vibration_class(list(0.0012 * (1 + 0.001 * np.sin(t))), ok)[0] == "settles"
    gone = SimpleNamespace(diverged=True, diverged_at=3134)
    cls, words = _vibration_class([0.01, 0.1, 1.0], gone)
    assert cls == "grows" and "3134" in words
