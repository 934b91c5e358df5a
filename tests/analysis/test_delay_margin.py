"""The delay margin: the thesis's claims on the beam through the analysis (one sample destabilises the manual
design, the LQ designs tolerate one but not two), the margin consistent with its rho array, its edges, several
inputs, bad arguments, and an interrupt that stops the scan by the work done."""

from __future__ import annotations

import _thread
import subprocess
import sys
import threading

import numpy as np
import pytest

import obdsmc
from obdsmc import _core, _scenario

from constructions import raises_naming, random_controller
from thesis_designs import section_4_3_design


def margin_of(rhos):
    """The largest j with rho[0..j] all < 1, or None."""
    j = -1
    for r in rhos:
        if not r < 1:
            break
        j += 1
    return None if j < 0 else j


DELAY_MARGIN_CHILD = """
import numpy as np, obdsmc
m = obdsmc.models.reduced_beam()
ctl = obdsmc.Controller(m, [1.0, 2.0], [0.3, 0.4], 0.25, 1.0)
try:
    obdsmc.delay_margin(ctl, max_delay=2001)
except obdsmc.ObdsmcError as e:
    print("error", str(e).startswith("max_delay"), e)
except BaseException as e:
    print("raised", type(e).__name__, e)
else:
    print("ran")
"""


def test_manual_design_meets_the_conditions_but_one_sample_destabilises_it(beam_designs):
    """Section 4.2.3 / Chapter 5: Conditions 1-2 and a stable observer hold, yet one sample of observer delay
    makes the loop unstable — the conditions are not sufficient with delay."""
    ctl = beam_designs["manual"]
    rep = ctl.report()
    assert rep.condition1 and rep.condition2
    assert np.max(np.abs(ctl.observer_eigenvalues())) < 1
    assert obdsmc.stability(ctl).stable
    s1 = obdsmc.stability(ctl, observer_delay=1)
    assert s1.rho > 1.1 and not s1.stable
    assert s1.dominant_part == "delay/mismatch"
    assert obdsmc.delay_margin(ctl, max_delay=3).margin == 0


@pytest.mark.parametrize("name", ["lq_identity", "lq_diag"])
def test_lq_designs_tolerate_one_sample_but_not_two(beam_designs, name):
    """Section 4.2.4: the LQ surfaces survive the one-sample delay the manual design does not; two samples are
    too many for either (the analysis's sharper statement)."""
    ctl = beam_designs[name]
    assert ctl.report().condition2
    assert obdsmc.stability(ctl, observer_delay=1).stable
    assert not obdsmc.stability(ctl, observer_delay=2).stable
    dm = obdsmc.delay_margin(ctl, max_delay=3)
    assert dm.margin == 1
    assert dm.margin > obdsmc.delay_margin(beam_designs["manual"], max_delay=3).margin


@pytest.mark.parametrize("kind", ["observer", "input"])
@pytest.mark.parametrize("other", [0, 2])
def test_delay_margin_is_consistent_with_its_rho_array(beam_designs, kind, other):
    rng = np.random.default_rng([31, other, len(kind)])
    ctls = [*beam_designs.values(), section_4_3_design(), random_controller(rng, 3, gamma=0.8),
            random_controller(rng, 2, gamma=-1.2)]
    margins = set()
    for ctl in ctls:
        dm = obdsmc.delay_margin(ctl, kind=kind, max_delay=6, other_delay=other)
        assert isinstance(dm, obdsmc.DelayMargin) and dm.kind == kind
        assert dm.rho.shape == (7,)
        want = [obdsmc.stability(ctl, **({"observer_delay": j, "input_delay": other} if kind == "observer" else
                                         {"observer_delay": other, "input_delay": j})).rho for j in range(7)]
        np.testing.assert_allclose(dm.rho, want, rtol=1e-12)
        assert dm.margin == margin_of(dm.rho)
        margins.add(dm.margin)
    assert None in margins and len(margins) >= 2  # the cases exercise both outcomes


def test_delay_margin_edges(beam_designs):
    ctl = beam_designs["lq_diag"]
    dm = obdsmc.delay_margin(ctl, max_delay=0)
    assert dm.rho.shape == (1,) and dm.margin == 0
    # Stable for every delay examined: the margin is max_delay itself. A scalar loop with small gains
    # (a = 0.5, observer pole 0.3, L = gamma - a = -0.1): rho(d = 0..6) = 0.4, 0.316, 0.539, ... < 1.
    m = obdsmc.Model([[0.5]], [1.0], [1.0], 0.1)
    quiet = obdsmc.Controller(m, [1.0], [0.2], 0.6, 1.0)
    for kind in ("observer", "input"):
        dm = obdsmc.delay_margin(quiet, kind=kind, max_delay=6, other_delay=3)
        assert np.all(dm.rho < 1) and dm.margin == 6
    # The scalar loop without delay: eig = {gamma, a - h c} = {0.4, 0.3}.
    assert obdsmc.delay_margin(quiet, max_delay=1).rho[0] == pytest.approx(0.4, rel=1e-14)


# --- several inputs and outputs -------------------------------------------------------------------------------------

@pytest.mark.filterwarnings('ignore::obdsmc.ReferenceWarning')
def test_delay_margin_of_a_two_input_loop():
    """Two decoupled channels: the margin is the smaller of the two scalar loops' margins."""
    mdl = obdsmc.Model(np.diag([0.95, 0.9]), np.eye(2), np.eye(2), 0.1)
    both = obdsmc.Controller(mdl, np.eye(2), np.diag([0.5, 0.4]), [0.9, 0.6], 1.0)
    margin = obdsmc.delay_margin(both, max_delay=30)
    singles = []
    for i in range(2):
        one = obdsmc.Model([[mdl.A[i, i]]], [1.0], [1.0], 0.1)
        ctl = obdsmc.Controller(one, [1.0], [[0.5, 0.4][i]], [0.9, 0.6][i], 1.0)
        singles.append(obdsmc.delay_margin(ctl, max_delay=30))
    np.testing.assert_allclose(margin.rho, np.maximum(singles[0].rho, singles[1].rho), rtol=1e-9)
    assert margin.margin == min(s.margin for s in singles)


# --- bad inputs and interrupts --------------------------------------------------------------------------------------

def test_delay_margin_bad_kind_and_delays(beam_lq_identity):
    for kind in ("plant", "Observer", "", None, ["observer"]):
        raises_naming(obdsmc.ParameterError, "kind", obdsmc.delay_margin, beam_lq_identity, kind=kind)
    for bad in (-1, 1.5, "3", True):
        raises_naming(obdsmc.ParameterError, "max_delay", obdsmc.delay_margin, beam_lq_identity, max_delay=bad)
        raises_naming(obdsmc.ParameterError, "other_delay", obdsmc.delay_margin, beam_lq_identity, other_delay=bad)
    raises_naming(obdsmc.ParameterError, "max_delay", obdsmc.delay_margin, beam_lq_identity, max_delay=10**6)


@pytest.mark.parametrize("kind", ["observer", "input"])
def test_delay_margin_other_delay_beyond_the_loop_limit_is_named_as_other_delay(beam_lq_identity, kind):
    """Regression (fixed): the loop matrix's 2000-sample limit is reported as ``input_delay`` / ``observer_delay``, which the
    caller of delay_margin never passed; the argument is ``other_delay``."""
    raises_naming(obdsmc.ParameterError, "other_delay", obdsmc.delay_margin, beam_lq_identity, kind=kind, max_delay=0,
                  other_delay=2001, rho=True)


@pytest.mark.parametrize("max_delay", [147, 500, 3000, 200_000, 10**30])
def test_delay_margin_quotes_the_limit_it_enforces(max_delay):
    """Regression (fixed): a max_delay over the loop-order limit was refused quoting the loop matrix's 2000 samples
    or the 100000 samples of a delay argument, far from the 146 samples the scan accepts on the beam."""
    m = obdsmc.models.flexible_beam()
    H = obdsmc.observer_gain(m.A, m.C, [0.744 + 0.667j, 0.744 - 0.667j, 0.985 + 0.015j, 0.985 - 0.015j])
    ctl = obdsmc.Controller(m, obdsmc.lqsmc(m.A, m.B, np.eye(4)), H, 0.25, 1.0)
    with pytest.raises(obdsmc.ParameterError, match=r"^max_delay: .*at most 146 samples here$"):
        obdsmc.delay_margin(ctl, max_delay=max_delay, rho=True)
    assert obdsmc.delay_margin(ctl, max_delay=146).rho.shape == (147,)
    with pytest.raises(obdsmc.ParameterError, match=r"^other_delay: with observer_delay = 3000, .*order 6008 .*up to order 300"):
        obdsmc.delay_margin(ctl, max_delay=1, other_delay=3000, kind="input", rho=True)


def test_delay_margin_beyond_the_loop_limit_is_refused_up_front():
    """Regression (fixed): max_delay is bounded at 10000 but every loop matrix at 2000, so max_delay = 2001 first computes the
    eigenvalues of 2000 matrices of order up to ~4000 (hours) before failing on the 2001st, with an error that
    names ``observer_delay``. It should be refused at once, naming ``max_delay`` (or it should run)."""
    try:
        out = subprocess.run([sys.executable, "-c", DELAY_MARGIN_CHILD], capture_output=True, text=True,
                             timeout=6)
    except subprocess.TimeoutExpired:
        pytest.fail("delay_margin(max_delay=2001) neither returned nor raised within 6 s")
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.startswith("error True") or out.stdout.startswith("ran"), out.stdout


@pytest.mark.adversarial
def test_delay_margin_is_interruptible(reduced_parts, monkeypatch):
    """Ctrl-C stops a delay-margin scan between two of its pieces, long before its end (counted in pieces of the
    scan, not timed): the interrupt is sent once the first piece has returned, so it arrives while the scan is
    under way, and at most the piece in flight then finishes."""
    m, H, ctl, _ = reduced_parts
    scenario = _scenario.from_controller(ctl, require_xd=False)
    total = len(obdsmc.analysis._scan_pieces(scenario, "observer", 148, 0))
    assert total > 4
    pieces, senders = [], []
    real = _core.delay_rhos

    def counted(scenario, kind, max_delay, start=None, stop=None):
        out = real(scenario, kind, max_delay, start, stop)
        if start is not None and stop is not None and stop > start:
            pieces.append((start, stop))
            if len(pieces) == 1:
                senders.append(threading.Thread(target=_thread.interrupt_main))
                senders[0].start()
        return out

    monkeypatch.setattr(_core, "delay_rhos", counted)
    with pytest.raises(KeyboardInterrupt):
        obdsmc.delay_margin(ctl, max_delay=148)
    senders[0].join()
    assert len(pieces) <= 2 < total, (pieces, total)
