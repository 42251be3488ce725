"""The benchmarks' unit of time: one `pinocchio.crba` call on the paper's arm.

Machines here differ up to 5x in speed, so the benchmarks state timings in this unit, measured
in the same process as the figure they divide.
"""

from __future__ import annotations

import timeit

import numpy as np
import pinocchio as pin

from spacepeg import paper
from spacepeg.experiments import paper_arm
from spacepeg.model import Arm


def crba_time(arm: Arm | None = None, repeat: int = 7, number: int = 20000) -> float:
    """Wall time of one `pinocchio.crba` call on `arm` (default: the paper's) at Q_INI1 [s],
    best of `repeat` x `number`."""
    arm = paper_arm() if arm is None else arm
    data = arm.model.createData()
    q = np.asarray(paper.Q_INI1, float)
    timer = timeit.Timer(lambda: pin.crba(arm.model, data, q))
    return min(timer.repeat(repeat, number)) / number
