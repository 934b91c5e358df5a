"""obdsmc: observer-based discrete sliding mode control.

Hyperplane design (``place_g``, ``lqsmc``), the equivalent matrices of Theorem 1, observer gains and
discretisation, after the thesis *Hyperplane design in observer-based discrete sliding mode control*.
The numerical work is done by the Rust core in :mod:`obdsmc._core`.
"""

from typing import TYPE_CHECKING as _TYPE_CHECKING

from obdsmc import analysis as _analysis
from obdsmc import chapter5 as _chapter5  # Chapter 5's research directions
from obdsmc import control as _control
from obdsmc import design as _design
from obdsmc import models
from obdsmc import reference as _reference
from obdsmc import sweeps as _sweeps
from obdsmc import delay as _delay  # delay-aware design
from obdsmc import certify  # certificates beyond local stability (obdsmc.certify.report)
from obdsmc import _core
from obdsmc._core import __version__
from obdsmc.analysis import *  # noqa: F403  (the names in obdsmc.analysis.__all__)
from obdsmc.chapter5 import *  # noqa: F403  (the names in obdsmc.chapter5.__all__)
from obdsmc.control import *  # noqa: F403  (the names in obdsmc.control.__all__)
from obdsmc.design import *  # noqa: F403  (the names in obdsmc.design.__all__)
from obdsmc.reference import *  # noqa: F403  (the names in obdsmc.reference.__all__)
from obdsmc.sweeps import *  # noqa: F403  (the names in obdsmc.sweeps.__all__)
from obdsmc.delay import *  # noqa: F403  (the names in obdsmc.delay.__all__)
from obdsmc.certify import *  # noqa: F403  (the names in obdsmc.certify.__all__)

# The exception classes, from the extension's one table (rust/python/errors.rs).
_ERRORS = [name for name, _parent, _doc in _core.ERRORS]
globals().update({name: getattr(_core, name) for name in _ERRORS})

if _TYPE_CHECKING:
    # What the line above creates, spelled out for type checkers (tests/test_docs.py checks that the stub's classes
    # are _core.ERRORS's; tests/test_typing.py that these names are the same list).
    from obdsmc._core import (
        NonFiniteError as NonFiniteError,
        NotControllableError as NotControllableError,
        NotObservableError as NotObservableError,
        NumericalError as NumericalError,
        ObdsmcError as ObdsmcError,
        ParameterError as ParameterError,
        PoleError as PoleError,
        RiccatiError as RiccatiError,
        ShapeError as ShapeError,
        SurfaceError as SurfaceError,
        WeightError as WeightError,
    )

__all__ = (sorted(_ERRORS + _design.__all__ + _control.__all__ + _analysis.__all__ + _sweeps.__all__
                 + _reference.__all__ + _delay.__all__ + _chapter5.__all__ + certify.__all__)
           + ["__version__", "models"])
