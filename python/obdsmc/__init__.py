"""obdsmc: observer-based discrete sliding mode control.

Hyperplane design (``place_g``, ``lqsmc``), the equivalent matrices of Theorem 1, observer gains and
discretisation, after the thesis *Hyperplane design in observer-based discrete sliding mode control*.
The numerical work is done by the Rust core in :mod:`obdsmc._core`.
"""

from typing import TYPE_CHECKING as _TYPE_CHECKING

# Every public name is imported from here; each lives in the module named for what it holds.
from obdsmc import _core
from obdsmc import lti as _lti  # ctrb, obsv, acker, dare, dlqr, c2d
from obdsmc import forms as _forms  # regular_form, canonical_form
from obdsmc import design as _design  # place_g, lqsmc, sliding_matrix, equivalent_matrix, design_report, batches
from obdsmc import observers as _observers  # observer_gain, kalman_gain
from obdsmc import references as _references  # xd_lqr, xd_from_reference, xd_lq, delayed_xd, reference_residual
from obdsmc import control as _control  # Model, Controller, simulate, Trajectory, sliding_gains
from obdsmc import trajectory_metrics as _trajectory_metrics  # metrics, channel_metrics, stepping_outputs
from obdsmc import sweeps as _sweeps  # sweep, SweepResult
from obdsmc import analysis as _analysis  # loop_matrix, stability, delay_margin, robust_lqsmc, robust_place_g
from obdsmc import delay as _delay  # with_input_delay, input_delay_design, robust_with_observers, observer_sweep
from obdsmc import chapter5 as _chapter5  # lqr_surface, ltr_observer, loop_transfer, frequency_shaped_lqsmc
from obdsmc import export as _export  # export_c, verify_export, ExportCheck, Runtime, fixed_point_check
from obdsmc import certify as _certify  # band, region_of_attraction, invariant_set
from obdsmc import models  # the thesis's plants and the quadruple tank
from obdsmc._core import __version__
from obdsmc.lti import *  # noqa: F403
from obdsmc.forms import *  # noqa: F403
from obdsmc.design import *  # noqa: F403
from obdsmc.observers import *  # noqa: F403
from obdsmc.references import *  # noqa: F403
from obdsmc.control import *  # noqa: F403
from obdsmc.trajectory_metrics import *  # noqa: F403
from obdsmc.sweeps import *  # noqa: F403
from obdsmc.analysis import *  # noqa: F403
from obdsmc.delay import *  # noqa: F403
from obdsmc.chapter5 import *  # noqa: F403
from obdsmc.export import *  # noqa: F403
from obdsmc.certify import *  # noqa: F403

# The exception classes, from the extension's one table (rust/python/errors.rs).
_ERRORS = [name for name, _parent, _doc in _core.ERRORS]
globals().update({name: getattr(_core, name) for name in _ERRORS})

if _TYPE_CHECKING:
    # What the line above creates, spelled out for type checkers (tests/project/test_docs.py checks that the
    # stub's classes are _core.ERRORS's; tests/project/test_typing.py that these names are the same list).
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

__all__ = (sorted(_ERRORS + _lti.__all__ + _forms.__all__ + _design.__all__ + _observers.__all__ + _references.__all__
                 + _control.__all__ + _trajectory_metrics.__all__ + _sweeps.__all__ + _analysis.__all__
                 + _delay.__all__ + _chapter5.__all__ + _export.__all__
                 + _certify.__all__)
           + ["__version__", "models"])
