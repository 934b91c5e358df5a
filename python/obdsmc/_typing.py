"""Type aliases of the public signatures (for type checkers and the documentation; nothing here runs code)."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

#: A float64 result array.
F64 = npt.NDArray[np.float64]
#: A complex result array (eigenvalues).
C128 = npt.NDArray[np.complex128]
