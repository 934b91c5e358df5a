"""obdsmc: observer-based discrete sliding mode control.

Hyperplane design (``place_g``, ``lqsmc``), the equivalent matrices of Theorem 1, observer gains and
discretisation, after the thesis *Hyperplane design in observer-based discrete sliding mode control*.
The numerical work is done by the Rust core in :mod:`obdsmc._core`.
"""

from obdsmc._core import (
    NonFiniteError,
    NotControllableError,
    NotObservableError,
    NumericalError,
    ObdsmcError,
    ParameterError,
    PoleError,
    RiccatiError,
    ShapeError,
    SurfaceError,
    WeightError,
    __version__,
)
from obdsmc.design import (
    CanonicalForm,
    DesignReport,
    acker,
    c2d,
    canonical_form,
    ctrb,
    dare,
    design_report,
    dlqr,
    equivalent_matrix,
    kalman_gain,
    lqsmc,
    observer_gain,
    place_g,
    sliding_matrix,
)

__all__ = [
    "CanonicalForm",
    "DesignReport",
    "NonFiniteError",
    "NotControllableError",
    "NotObservableError",
    "NumericalError",
    "ObdsmcError",
    "ParameterError",
    "PoleError",
    "RiccatiError",
    "ShapeError",
    "SurfaceError",
    "WeightError",
    "__version__",
    "acker",
    "c2d",
    "canonical_form",
    "ctrb",
    "dare",
    "design_report",
    "dlqr",
    "equivalent_matrix",
    "kalman_gain",
    "lqsmc",
    "observer_gain",
    "place_g",
    "sliding_matrix",
]
