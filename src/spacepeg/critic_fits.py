"""Experiment 3's controller terms in one run: the RMS of each sliding-mode term and the
least-squares fits of the critic's policy and identified drift (a campaign row's
`TERM_COLUMNS`, NaN for the other controllers)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from . import paper

if TYPE_CHECKING:
    from .experiments import ExperimentResult

__all__ = ["TERM_COLUMNS", "controller_terms"]

TERM_COLUMNS = (
    "term_ks_rms",
    "term_switch_rms",
    "term_switch_rms_eps0.05",
    "term_switch_rms_eps0.005",
    "term_compensation_rms",
    "critic_u_gain_s",
    "critic_u_gain_d",
    "critic_u_r2",
    "critic_drift_gain_d",
)
"""Experiment 3's controller terms along the tool z-axis, NaN for the other controllers.

RMS over the contact phases (settle, search, insertion) [N] of K s_z, eta tanh(s_z/epsilon)
(at the run's epsilon and, on the same trajectory, at 0.05 and 0.005 m/s) and of the critic's
compensation F_u = -u*. The least-squares fit u* = a + g_s s_z + g_d d_e over the critic's
control steps: g_s [N s/m] (the damping F_u adds is -g_s), g_d [-] (the force feedback it adds
on d_e is -g_d) and its R^2. critic_drift_gain_d [-]: the slope on d_n of the drift
f = ds_n/dt_n - u_n - d_n the critic identifies, fitted on (1, s_n, d_n): about k_pf if d_e
enters s_dot with the gain (1 + k_pf) while the critic's model gives it 1.
"""


def _lstsq(X: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, float]:
    coef, *_ = np.linalg.lstsq(X, y, rcond=None)
    resid = y - X @ coef
    total = float(np.sum((y - y.mean()) ** 2))
    return coef, (1.0 - float(resid @ resid) / total) if total > 0 else float("nan")


def controller_terms(result: ExperimentResult, epsilon: float | None = None) -> dict[str, float]:
    """`TERM_COLUMNS` of one `ExperimentResult` (NaN unless it is experiment 3)."""
    out = dict.fromkeys(TERM_COLUMNS, float("nan"))
    log = result.log
    if result.n != 3 or "s_z" not in log.internals:
        return out
    smc = paper.SMC
    eps = smc["epsilon"] if epsilon is None else epsilon
    contact = log.phase_mask("settle", "search", "insertion")
    s = np.asarray(log.internals["s_z"], float)[contact]
    if s.size == 0:
        return out

    def rms(x: ArrayLike) -> float:
        return float(np.sqrt(np.mean(np.square(x))))

    out["term_ks_rms"] = rms(smc["K"] * s)
    out["term_switch_rms"] = rms(smc["eta"] * np.tanh(s / eps))
    out["term_switch_rms_eps0.05"] = rms(smc["eta"] * np.tanh(s / 0.05))
    out["term_switch_rms_eps0.005"] = rms(smc["eta"] * np.tanh(s / 0.005))
    critic = result.critic
    if critic is None or len(critic.samples) < 4:
        return out
    out["term_compensation_rms"] = rms(np.asarray(log.internals["compensation_force"])[contact])
    S = np.array(critic.samples, float)  # (s, u_prev, d_e, s_dot) per update
    s_k, u_next, d_k = S[:-1, 0], S[1:, 1], S[:-1, 2]  # u* of step k is u_prev of step k + 1
    X = np.column_stack([np.ones_like(s_k), s_k, d_k])
    coef, r2 = _lstsq(X, u_next)
    out["critic_u_gain_s"], out["critic_u_gain_d"], out["critic_u_r2"] = coef[1], coef[2], r2
    p = critic.params
    drift = (
        S[:, 3] * critic.time_scale / p.s_scale - S[:, 1] / p.force_scale - S[:, 2] / p.force_scale
    )
    Xn = np.column_stack([np.ones(len(S)), S[:, 0] / p.s_scale, S[:, 2] / p.force_scale])
    out["critic_drift_gain_d"] = float(_lstsq(Xn, drift)[0][2])
    return out
