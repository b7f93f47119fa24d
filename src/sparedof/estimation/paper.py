"""The paper's printed numbers (Hosoda & Asada, §3.1), as reference data.

``PAPER_JACOBIAN`` is the true 8×4 feature Jacobian the paper prints (mislabelled
Ĵ(0) there, see docs/notes/paper-corrections.md): rank 3, null vector ∝ (0, 2/3, −1, 1), px/rad.
``PAPER_PRIOR`` is its initial estimate Ĵ(0) = 100·[I; I], px/rad. Both are
read-only: the linear-plant tests and benchmarks of the estimator start from them.
"""

from __future__ import annotations

import numpy as np

PAPER_JACOBIAN = np.array(
    [
        [2300, 0, 0, 0],
        [100, 0, 1300, 1300],
        [2400, 300, 200, 0],
        [0, 0, 1300, 1300],
        [2400, -300, -200, 0],
        [100, 0, 1300, 1300],
        [2300, 0, 0, 0],
        [0, 0, 1300, 1300],
    ],
    dtype=float,
)
PAPER_JACOBIAN.flags.writeable = False

PAPER_PRIOR = 100.0 * np.vstack([np.eye(4), np.eye(4)])
PAPER_PRIOR.flags.writeable = False
