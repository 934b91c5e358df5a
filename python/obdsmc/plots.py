"""Figures of the thesis's Chapter 4, drawn with matplotlib.

- :func:`plot_trajectory` — the layout of Figures 4.3–4.7: every desired state beside the actual (or, for a
  plant of another order than the design model, the estimated) state, and a panel per channel for the outputs,
  the output errors, the control inputs and the sliding variables with their boundary layers.
- :func:`plot_beam_frequency_response` — Figure 4.1, the magnitude of the continuous beam of Section 4.1.

The functions build a :class:`matplotlib.figure.Figure` directly, without :mod:`matplotlib.pyplot`: nothing
is shown, no global figure list grows (there is nothing to close), and ``fig.savefig("x.png")`` renders with
the Agg backend. In a notebook the returned figure displays itself.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Literal, cast

import numpy as np
import numpy.typing as npt

from obdsmc import models
from obdsmc._typing import F64

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = ["beam_frequency_response", "channel_labels", "plot_beam_frequency_response", "plot_trajectory",
           "state_names"]

# State names of the built-in models, keyed by the start of Model.name (see obdsmc.models).
_STATE_NAMES = {
    "flexible beam": ["x1: position", "x2: velocity", "x3: flexible mode", "x4: flexible mode"],
    "double integrator": ["x1: velocity", "x2: position"],
}

# One style, one meaning, in the state and the output panels (the figure has one legend).
_DESIRED: dict[str, Any] = dict(color="black", lw=1.6, ls="--", label="desired ($x_d$, $C x_d$)")
_ACTUAL: dict[str, Any] = dict(color="tab:blue", lw=1.2, label="plant ($x$, $y$)")
_ESTIMATE: dict[str, Any] = dict(color="tab:orange", lw=1.0, alpha=0.9, label=r"estimate ($\hat{x}$, $C\hat{x}$)")


def figure(**kw: Any) -> Figure:
    """A matplotlib ``Figure`` not attached to pyplot (matplotlib is imported only when a figure is made)."""
    from matplotlib.figure import Figure

    return Figure(**kw)


def state_names(model: Any) -> list[str]:  # a Model, or anything with n, name (and state_names)
    """Labels of the states of ``model``: its ``state_names`` attribute if it has one, the names of the
    built-in models of :mod:`obdsmc.models`, else ``x1, ..., xn``."""
    names = getattr(model, "state_names", None)
    if names is not None and len(names) == model.n:
        return list(names)
    for prefix, known in _STATE_NAMES.items():
        if model.name.startswith(prefix) and len(known) == model.n:
            return list(known)
    return [f"x{i + 1}" for i in range(model.n)]


def _mark_divergence(ax: Axes, tr: Any) -> None:
    if tr.diverged:
        t_div = (tr.diverged_at if tr.diverged_at is not None else len(tr.t)) * tr.controller.model.Ts
        ax.axvline(t_div, color="red", lw=1.0, ls=":")


def _symlog_if_diverged(ax: Axes, tr: Any, values: Any, linthresh: float) -> None:
    """A diverged run grows by orders of magnitude before it stops, so that on a linear axis its first seconds
    are a flat line: its panels get a symmetric-log axis, linear within ``±linthresh`` (the scale of the run
    before it grew: the desired signal, the boundary layer, ...) and logarithmic beyond."""
    v = np.abs(np.asarray(values, dtype=float))
    v = v[np.isfinite(v)]
    if not tr.diverged or not v.size or not (np.isfinite(linthresh) and linthresh > 0) or v.max() <= 10 * linthresh:
        return
    from matplotlib.ticker import FixedLocator, NullLocator

    ax.set_yscale("symlog", linthresh=linthresh, linscale=1.5)
    # Ticks at 0 and at decades beyond the linear part only (matplotlib's would crowd it), at most 4 a side.
    lo, hi = int(np.ceil(np.log10(linthresh))), int(np.ceil(np.log10(v.max())))
    decades = 10.0 ** np.arange(lo, hi + 1, max(1, -(-(hi - lo + 1) // 4)))
    ax.yaxis.set_major_locator(FixedLocator(np.concatenate([-decades[::-1], [0.0], decades]).tolist()))
    ax.yaxis.set_minor_locator(NullLocator())
    ax.set_ylabel(f"symlog: linear within ±{linthresh:.2g}", fontsize=8)


def _early_scale(x: Any, fraction: float = 0.2) -> float:
    """The largest magnitude over the first ``fraction`` of the samples (at least one sample), 0 for none."""
    x = np.abs(np.asarray(x, dtype=float))
    if not x.size:
        return 0.0
    head = x[:max(1, int(fraction * len(x)))]
    head = head[np.isfinite(head)]
    return float(head.max()) if head.size else 0.0


def _unit(text: str, unit: str | None) -> str:
    return f"{text} ({unit})" if unit else text


def channel_labels(model: Any, kind: Literal["input", "output"]) -> list[str]:
    """The label of each input (``kind="input"``) or output of ``model``, as the exported tables name them:
    ``u[name]`` / ``y[name]`` from its ``input_names`` / ``output_names``, else ``u[i]`` / ``y[i]`` (from 0).

    Parameters
    ----------
    model : Model
    kind : {"input", "output"}

    Returns
    -------
    list of str
        ``m`` (``p``) labels.

    Examples
    --------
    >>> import numpy as np, obdsmc
    >>> m = obdsmc.Model(np.eye(2) / 2, np.eye(2), np.eye(2), 0.1, input_names=["pump1", "pump2"])
    >>> obdsmc.plots.channel_labels(m, "input"), obdsmc.plots.channel_labels(m, "output")
    (['u[pump1]', 'u[pump2]'], ['y[0]', 'y[1]'])
    """
    count = model.m if kind == "input" else model.p
    names = getattr(model, f"{kind}_names", None)
    letter = "u" if kind == "input" else "y"
    return [f"{letter}[{names[i] if names is not None else i}]" for i in range(count)]


def _columns(x: Any, count: int) -> F64:
    """A signal of one row per sample as ``(len, count)`` (a one-channel signal is 1-D)."""
    return cast(F64, np.asarray(x, dtype=float).reshape(-1, count))


def _legend(fig: Any, axes: list[Axes]) -> None:
    """One legend for the figure, below the panels: every labelled line once (the same style means the same thing
    in every panel), so that no legend sits on the data. With the constrained layout (a new figure's) the legend
    gets its own space."""
    handles, labels = [], []
    for ax in axes:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            if lab not in labels:
                handles.append(h)
                labels.append(lab)
    if handles:
        fig.legend(handles, labels, loc="outside lower center", ncol=min(len(labels), 5), fontsize=8, frameon=False)


# tr is an obdsmc.Trajectory, not named in the annotation: plots is a layer below control, which imports it.
def plot_trajectory(tr: Any, title: str | None = None, *, fig: Figure | None = None) -> Figure:
    """Figures 4.3–4.7 for one simulated run, with a panel per channel for ``m`` inputs and ``p`` outputs.

    Top rows: one panel per state of the design model with the desired state ``xd`` (dashed), the estimate
    ``xh`` and, when the plant has the design model's order, the plant state ``x``. Then, for one input and one
    output, one row: the plant output ``y`` with the desired output ``C xd`` and the output estimate ``C xh``; the
    output error ``e = y - C xd``; the control input ``u``; the sliding variable ``s`` with the boundary layer
    ``±phi``. For ``m > 1`` inputs or ``p > 1`` outputs, four rows: the ``p`` outputs, the ``p`` output errors,
    the ``m`` control inputs and the ``m`` sliding variables ``s_i`` with their layers ``±phi_i``, one panel
    each, titled by the channel's name (the model's ``output_names``, ``input_names``) or index as in
    :meth:`Trajectory.to_pandas <obdsmc.Trajectory.to_pandas>`. One legend, below the panels, explains the line
    styles (the same in every panel), so that none covers the data. A diverged run is marked by a red dotted
    line at the sample that left the divergence bound, and by the title.

    Parameters
    ----------
    tr : Trajectory
        From :func:`obdsmc.simulate`.
    title : str, optional
        Figure title (default: the design model and plant names).
    fig : matplotlib.figure.Figure or SubFigure, optional
        Draw into this (empty) figure or subfigure, for instance one of ``Figure.subfigures`` beside other
        plots; by default a new figure (constrained layout). The model's units, when it has them, label the
        panels.

    Returns
    -------
    matplotlib.figure.Figure
        ``fig`` when given. Its axes are the state panels, then the outputs, errors, inputs and sliding
        variables (each channel in order): ``n + 4`` panels for one input and one output, ``n + 2 p + 2 m``
        otherwise.

    Examples
    --------
    >>> import numpy as np, obdsmc
    >>> m = obdsmc.Model(np.diag([0.9, 0.8]), np.eye(2), np.eye(2), 0.1, output_names=["left", "right"])
    >>> ctl = obdsmc.Controller(m, np.eye(2), np.diag([0.5, 0.4]), [0.1, 0.2], 1.0)
    >>> tr = obdsmc.simulate(ctl, np.outer(np.minimum(np.arange(51) / 10, 1), [1.0, -2.0]))
    >>> fig = obdsmc.plots.plot_trajectory(tr)
    >>> len(fig.axes), fig.axes[2].get_title(), fig.axes[-1].get_title()
    (10, 'output y[left]', 'sliding variable $s_1$, layer ±φ = ±1')
    """
    m = tr.controller.model
    n, n_in, n_out = m.n, m.m, m.p
    single = n_in == 1 and n_out == 1
    same_order = tr.plant.n == n
    names = state_names(m)
    ncol_states = min(n, 4)
    nrow_states = -(-n // ncol_states)
    width = max(n_in, n_out, 1)
    if fig is None:
        ncols = max(ncol_states, 4 if single else width)
        fig = figure(figsize=(max(13.0, 3.2 * ncols), 2.9 * (nrow_states + (1 if single else 4)) + 0.4),
                     layout="constrained")
    units = getattr(m, "state_units", None) or [None] * n
    out_unit, in_unit = getattr(m, "output_unit", None), getattr(m, "input_unit", None)
    outer = fig.add_gridspec(2, 1, height_ratios=[nrow_states, 1 if single else 4])
    top = outer[0].subgridspec(nrow_states, ncol_states)
    t = tr.t
    drawn: list[Axes] = []
    for i in range(n):
        r, c = divmod(i, ncol_states)
        ax = fig.add_subplot(top[r, c])
        ax.plot(t, tr.xd[:, i], **_DESIRED)
        if same_order:
            ax.plot(t, tr.x[:, i], **_ACTUAL)
        ax.plot(t, tr.xh[:, i], **({**_ESTIMATE, "ls": ":"} if same_order else _ESTIMATE))
        ax.set_title(_unit(names[i], units[i]), fontsize=10)
        _finish(ax, tr)
        _symlog_if_diverged(ax, tr, np.concatenate([tr.x[:, i] if same_order else tr.xh[:, i], tr.xh[:, i]]),
                            float(np.max(np.abs(tr.xd_full[:, i]), initial=0.0)) or _early_scale(tr.xh[:, i]))
        drawn.append(ax)
    if single:
        low = outer[1].subgridspec(1, 4)
        slots = {"y": [low[0]], "e": [low[1]], "u": [low[2]], "s": [low[3]]}
    else:
        # One grid for the four rows, lcm(m, p) columns wide: a row of c panels gives each lcm/c columns, so that
        # the layout engine spaces the panels of every row alike.
        span = int(np.lcm(n_in, n_out))
        low = outer[1].subgridspec(4, span)
        slots = {key: [low[row, j * (span // count):(j + 1) * (span // count)] for j in range(count)]
                 for row, (key, count) in enumerate((("y", n_out), ("e", n_out), ("u", n_in), ("s", n_in)))}
    y, yd, yh = (_columns(a, n_out) for a in (tr.y, tr.y_desired, tr.y_estimate))
    r_full = _columns(tr.xd_full @ m.C2.T, n_out)
    out_labels, in_labels = channel_labels(m, "output"), channel_labels(m, "input")
    for l, spec in enumerate(slots["y"]):
        ax = fig.add_subplot(spec)
        ax.plot(t, yd[:, l], **_DESIRED)
        ax.plot(t, y[:, l], **_ACTUAL)
        ax.plot(t, yh[:, l], **{**_ESTIMATE, "ls": ":"})
        name = (getattr(m, "output_name", None) or "output") if single else f"output {out_labels[l]}"
        ax.set_title(_unit(name, out_unit), fontsize=10)
        _finish(ax, tr)
        _symlog_if_diverged(ax, tr, y[:, l], float(np.max(np.abs(r_full[:, l]), initial=0.0)) or _early_scale(y[:, l]))
        drawn.append(ax)
    e = y - yd
    for l, spec in enumerate(slots["e"]):
        ax = fig.add_subplot(spec)
        ax.plot(t, e[:, l], color="tab:red", lw=1.0)
        step = abs(float(r_full[-1, l] - r_full[0, l])) if len(r_full) else 0.0
        scale = float(np.max(np.abs(r_full[:, l]), initial=0.0))
        e_title = _unit("output error $e = y - C x_d$" if single else f"output error {out_labels[l]} - $C x_d$",
                        out_unit)
        e_max = float(np.max(np.abs(e[:, l]), initial=0.0))
        if not tr.diverged and np.isfinite(e_max) and e_max <= 1e-9 * max(step, scale, 1e-300):
            # Round-off: tick labels carry their own exponents (a "1e-15" offset above the axis collides with the
            # title).
            from matplotlib.ticker import FuncFormatter

            ax.yaxis.set_major_formatter(FuncFormatter(lambda val, _pos: "0" if val == 0 else f"{val:.0e}"))
            e_title += ": round-off"
        ax.set_title(e_title, fontsize=10)
        _finish(ax, tr)
        _symlog_if_diverged(ax, tr, e[:, l], 0.02 * step or _early_scale(e[:, l]))
        drawn.append(ax)
    u, s = _columns(tr.u, n_in), _columns(tr.s, n_in)
    for i, spec in enumerate(slots["u"]):
        ax = fig.add_subplot(spec)
        ax.plot(t, u[:, i], color="tab:green", lw=1.0)
        name = (getattr(m, "input_name", None) or "u") if single else in_labels[i]
        ax.set_title(_unit(f"control input {name}", in_unit), fontsize=10)
        _finish(ax, tr)
        _symlog_if_diverged(ax, tr, u[:, i], _early_scale(u[:, i]))
        drawn.append(ax)
    phis = np.broadcast_to(np.asarray(tr.controller.phi, dtype=float), (n_in,))
    for i, spec in enumerate(slots["s"]):
        ax = fig.add_subplot(spec)
        phi = float(phis[i])
        ax.plot(t, s[:, i], color="tab:purple", lw=1.0)
        ax.axhspan(-phi, phi, color="tab:purple", alpha=0.12,
                   label=f"boundary layer ±φ = ±{phi:g}" if single else "boundary layer $|s_i| \\leq φ_i$")
        ax.set_title(r"sliding variable $s = G(x_d - \hat{x})$" if single
                     else f"sliding variable $s_{i}$, layer ±φ = ±{phi:g}", fontsize=10)
        _finish(ax, tr)
        # Linear within the boundary layer, where the law (3.3) is linear: the layer stays visible.
        _symlog_if_diverged(ax, tr, s[:, i], phi)
        drawn.append(ax)
    # The output panels first: their estimate is dotted beside the plant's output, as in the state panels when the
    # plant has the model's order.
    _legend(fig, drawn[n:] + drawn[:n])
    if title is None:
        title = m.name or "design model"
        if tr.plant is not m:
            title += f" → plant: {tr.plant.name or 'unnamed'}"
    status = (f"DIVERGED at step {tr.diverged_at} (t = {tr.diverged_at * m.Ts:.2f} s)" if tr.diverged
              else "bounded")
    if not same_order:
        status += f"; plant of order {tr.plant.n}, design model of order {n}: states compared with the estimate"
    fig.suptitle(f"{title}\n{status}", fontsize=11, color="red" if tr.diverged else "black")
    return fig


def _finish(ax: Axes, tr: Any) -> None:
    """The time axis, the grid and the divergence mark of a panel."""
    ax.set_xlabel("t (s)")
    ax.grid(alpha=0.3)
    _mark_divergence(ax, tr)


def beam_frequency_response(f_hz: npt.ArrayLike, *, damping: Literal["printed", "physical"] = "printed") -> F64:
    """``|C (j w I - A_c)^-1 B_c|`` in dB of the continuous beam of Section 4.1 at the frequencies ``f_hz`` (Hz).

    Parameters
    ----------
    f_hz : array_like
        Frequencies in Hz, positive.
    damping : {"printed", "physical"}
        Sign of the damping entry, see :func:`obdsmc.models.flexible_beam_continuous`.

    Returns
    -------
    ndarray
        Magnitudes in dB, one per frequency.
    """
    Ac, Bc, C = models.flexible_beam_continuous(damping=damping)
    f = np.asarray(f_hz, dtype=float).reshape(-1)
    eye = np.eye(Ac.shape[0])
    g = np.array([C @ np.linalg.solve(2j * np.pi * fk * eye - Ac, Bc) for fk in f])
    return cast(F64, 20 * np.log10(np.abs(g)))


def plot_beam_frequency_response(f_hz: npt.ArrayLike | None = None, *, title: str | None = None,
                                 ax: Axes | None = None) -> Figure:
    """Figure 4.1: the continuous beam's magnitude ``|C (j w I - A_c)^-1 B_c|`` in dB against frequency in Hz.

    Both damping signs are drawn (they differ only within a few hundredths of a hertz of the resonance); the
    pole pair at ``f_rp`` = 5.8 Hz and the zero pair at ``f_rz`` = 6 Hz are marked.

    Parameters
    ----------
    f_hz : array_like, optional
        Frequencies in Hz (default: 0.1 to 100 Hz, log spaced, dense near the resonance).
    title : str, optional
    ax : matplotlib.axes.Axes, optional
        Draw into these axes (default: a new figure's).

    Returns
    -------
    matplotlib.figure.Figure
        The figure of ``ax`` when given.
    """
    p = models.BEAM_PARAMETERS
    if f_hz is None:
        f_hz = np.unique(np.concatenate([
            np.logspace(-1, 2, 1200),
            np.linspace(p["f_rp"] - 0.3, p["f_rz"] + 0.3, 4000),
        ]))
    f = np.asarray(f_hz, dtype=float)
    if ax is None:
        fig = figure(figsize=(8, 4.5), layout="constrained")
        ax = fig.add_subplot()
    else:
        fig = cast("Figure", ax.figure)  # a Figure for axes of a figure (a SubFigure only inside one)
    mag = beam_frequency_response(f, damping="printed")
    ax.semilogx(f, mag, color="tab:blue", lw=1.4, label="printed damping sign (+2ζω)")
    ax.semilogx(f, beam_frequency_response(f, damping="physical"), color="tab:orange", lw=1.0, ls="--",
                label="physical damping sign (−2ζω)")
    near = (f > 0.9 * p["f_rp"]) & (f < 1.1 * p["f_rz"])
    if near.any():
        fn, mn = f[near], mag[near]
        i, j = np.argmax(mn), np.argmin(mn)
        ax.annotate(f"resonant poles, {p['f_rp']:g} Hz", (fn[i], mn[i]), xytext=(-110, 20),
                    textcoords="offset points", fontsize=8, arrowprops=dict(arrowstyle="->", lw=0.8))
        ax.annotate(f"zeros, {p['f_rz']:g} Hz", (fn[j], mn[j]), xytext=(30, -10), textcoords="offset points",
                    fontsize=8, arrowprops=dict(arrowstyle="->", lw=0.8))
    ax.set_xlim(f.min(), f.max())
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel(r"$|C(j\omega I - A_c)^{-1}B_c|$ (dB)")
    ax.set_title(title or f"Figure 4.1: slender beam with a flexible mode (ζ = {p['zeta']:g}), output x1")
    ax.grid(which="both", alpha=0.3)
    ax.legend(fontsize=8)
    return fig
