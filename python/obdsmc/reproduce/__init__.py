"""``obdsmc reproduce``: the thesis's numbers, simulations and figures recomputed, and the studies beyond it.

One module per study, each writing its files to the output folder and echoing its tables:

- :mod:`obdsmc.reproduce.thesis` — the designs the thesis prints numbers for (``designs.md``), the closed loops of
  Chapter 4 (``results.md``, ``results.csv``), the residual vibration of Section 4.3 and Figures 4.1, 4.3-4.7;
- :mod:`obdsmc.reproduce.analysis` — exact stability of the delayed Chapter 4 loops (``analysis.md``, ``.csv``);
- :mod:`obdsmc.reproduce.sweep` — the Section 4.2.4 LQ weights tried exhaustively (``sweep.md``, ``.csv``);
- :mod:`obdsmc.reproduce.delay` — where the delay sits, designs that see it, the observer as a design variable
  (``delay.md``, ``.csv``, and the section "What the Chapter 4 results assume" at the end of ``results.md``);
- :mod:`obdsmc.reproduce.chapter5` — the thesis's three research directions tried on the beam (``chapter5.md``);
- :mod:`obdsmc.reproduce.mimo` — several inputs and outputs: Johansson's quadruple tank (``mimo.md``, ``.csv``);
- :mod:`obdsmc.reproduce.reaching` — the switching laws side by side on the beam and the quadruple tank
  (``reaching.md``, ``.csv``, ``fig_reaching.png``).

What they share — the printed observer eigenvalues and the Chapter 4 designs on the beam — is
:mod:`obdsmc.reproduce.beam`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable

from obdsmc.reproduce.analysis import reproduce_analysis
from obdsmc.reproduce.beam import BEAM_OBSERVER_POLES, REDUCED_OBSERVER_POLES
from obdsmc.reproduce.certify import reproduce_certify
from obdsmc.reproduce.chapter5 import reproduce_chapter5
from obdsmc.reproduce.delay import reproduce_delay
from obdsmc.reproduce.mimo import reproduce_mimo
from obdsmc.reproduce.reaching import reproduce_reaching
from obdsmc.reproduce.sweep import reproduce_sweep
from obdsmc.reproduce.thesis import reproduce_thesis

__all__ = ["BEAM_OBSERVER_POLES", "REDUCED_OBSERVER_POLES", "reproduce"]


def reproduce(out: str | Path = "obdsmc-results", *, echo: Callable[[str], object] = print,
              certify: bool = False) -> list[Path]:
    """Run every study into the folder ``out`` (created if need be), echo their tables and the files written;
    return the files written. With ``certify`` also the certificates of the designs (``certify.md``; it needs the
    extra ``obdsmc[certify]`` and its LMI solves take minutes)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    written = reproduce_thesis(out, echo=echo)
    written += reproduce_analysis(out, echo=echo)
    echo("")
    written += reproduce_sweep(out, echo=echo)
    echo("")
    written += reproduce_delay(out, echo=echo)  # after the thesis part: it appends to results.md
    written += reproduce_chapter5(out, echo=echo)
    written += reproduce_mimo(out, echo=echo)
    echo("")
    written += reproduce_reaching(out, echo=echo)
    if certify:
        echo("")
        written += reproduce_certify(out, echo=echo)
    echo("")
    for p in written:
        echo(f"wrote {p}")
    return written
