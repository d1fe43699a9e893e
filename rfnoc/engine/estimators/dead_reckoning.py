"""Dead reckoning: the EKF's prediction alone, never updated. The pose is integrated from the
commanded wheel speeds through the exact arc, and its covariance grows by the wheel noise
(A P A' + q B B', :func:`.ekf.propagate`); what is heard, and negative information, are ignored.
The baseline that says what the radio buys: every metric is reported as for any estimator, the
NEES against this covariance included; the NIS is NaN (nothing is ever compared with a reading).
"""

from __future__ import annotations

import numpy as np

from ..jit import step
from .ekf import predict
from .gaussian import init, size, summary

__all__ = ["init", "predict", "size", "summary", "update"]


@step
def update(b, st, f, z, heard, heard_ids, count, z_mean, z_var, est):
    return np.nan, np.nan
