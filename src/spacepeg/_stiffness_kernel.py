"""The compiled single-posture compliance of `spacepeg.stiffness` (numba).

Its own module so that `stiffness` does not import the simulator's kernels (and through them
`contact`, a higher layer); it calls no other compiled function, so numba's per-file cache
cannot keep a stale callee. Units: SI (m, rad, N m/rad).
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["frame_placements", "posture_compliance"]


@njit(cache=True)
def frame_placements(
    Rs: np.ndarray, ts: np.ndarray, slot: np.ndarray, f_R: np.ndarray, f_t: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """World placements (Rf (k, 3, 3), tf (k, 3)) of frames fixed in slots: frame i is
    (f_R[i], f_t[i]) in the slot placed at (Rs[slot[i]], ts[slot[i]])."""
    k = slot.shape[0]
    Rf, tf = np.empty((k, 3, 3)), np.empty((k, 3))
    for i in range(k):
        s = slot[i]
        for a in range(3):
            acc_t = ts[s, a]
            for b in range(3):
                acc = 0.0
                for d in range(3):
                    acc += Rs[s, a, d] * f_R[i, d, b]
                Rf[i, a, b] = acc
                acc_t += Rs[s, a, b] * f_t[i, b]
            tf[i, a] = acc_t
    return Rf, tf


@njit(cache=True)
def posture_compliance(
    Rf: np.ndarray,
    tf: np.ndarray,
    c: int,
    v: np.ndarray,
    kc: np.ndarray,
    KT: np.ndarray,
    KB: np.ndarray,
    link_C: np.ndarray,
    out: np.ndarray,
) -> None:
    """C_J (Eq. 8), C_L (Eqs. 9-14) and C_C (Eq. 16) of one posture from its frames.

    The loops of `stiffness._compliance_of_frames` (the numpy reference) for p = 1: frame i
    in the tool frame is R_i = R_t^T R_f,i, r_i = R_t^T (t_f,i - t_t), its adjoint
    Ad_i = [[R_i, [r_i]x R_i], [0, R_i]].

    Args:
        Rf (k, 3, 3), tf (k, 3): world placements of the chain joints' axis frames (the
            first c), the link end frames, then the tool (last).
        c: number of chain joints; v (c,): their joint indices; kc, KT, KB (n,): control,
            torsional and bending stiffness [N m/rad].
        link_C (m, 6, 6): the links' Eq. (9) compliances.
        out (3, 6, 6): written: joint, link and control compliance.
    """
    k = Rf.shape[0]
    Rt, tt = Rf[k - 1], tf[k - 1]
    out[:] = 0.0
    Ad = np.zeros((6, 6))
    T = np.zeros((6, 6))
    for i in range(k - 1):
        R = np.zeros((3, 3))
        r = np.zeros(3)
        for a in range(3):
            acc_r = 0.0
            for b in range(3):
                acc = 0.0
                for d in range(3):
                    acc += Rt[d, a] * Rf[i, d, b]
                R[a, b] = acc
                acc_r += Rt[b, a] * (tf[i, b] - tt[b])
            r[a] = acc_r
        # Ad = [[R, [r]x R], [0, R]]
        for a in range(3):
            for b in range(3):
                Ad[a, b] = R[a, b]
                Ad[a + 3, b + 3] = R[a, b]
                Ad[a + 3, b] = 0.0
        for b in range(3):
            Ad[0, b + 3] = r[1] * R[2, b] - r[2] * R[1, b]
            Ad[1, b + 3] = r[2] * R[0, b] - r[0] * R[2, b]
            Ad[2, b + 3] = r[0] * R[1, b] - r[1] * R[0, b]
        if i < c:  # a joint: rotation columns 3, 4 (bending) and 5 (torsion, control)
            j = v[i]
            for col, inv in ((3, 1.0 / KB[j]), (4, 1.0 / KB[j]), (5, 1.0 / KT[j])):
                for a in range(6):
                    for b in range(6):
                        out[0, a, b] += Ad[a, col] * Ad[b, col] * inv
            inv_c = 1.0 / kc[j]
            for a in range(6):
                for b in range(6):
                    out[2, a, b] += Ad[a, 5] * Ad[b, 5] * inv_c
        else:  # a link: Ad C Ad^T
            C = link_C[i - c]
            for a in range(6):
                for b in range(6):
                    acc = 0.0
                    for d in range(6):
                        acc += Ad[a, d] * C[d, b]
                    T[a, b] = acc
            for a in range(6):
                for b in range(6):
                    acc = 0.0
                    for d in range(6):
                        acc += T[a, d] * Ad[b, d]
                    out[1, a, b] += acc
