"""The hot loop's linear algebra (`spacepeg._linalg`) against numpy.linalg: same bits."""

import numpy as np
import pytest

from spacepeg import _linalg


def _spd(n: int, seed: int) -> np.ndarray:
    a = np.random.default_rng(seed).normal(size=(n, n))
    return a @ a.T + n * np.eye(n)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_same_bits_as_numpy(seed):
    a = _spd(7, seed)
    b = np.random.default_rng(seed + 10).normal(size=(6, 7)).T  # non-contiguous, as J.T
    assert np.array_equal(_linalg.solve(a, b), np.linalg.solve(a, b))
    assert np.array_equal(_linalg.solve(a, b[:, 0]), np.linalg.solve(a, b[:, 0]))
    assert np.array_equal(_linalg.inv(a), np.linalg.inv(a))
    w, V = _linalg.eigh(a)
    w0, V0 = np.linalg.eigh(a)
    assert np.array_equal(w, w0) and np.array_equal(V, V0)


def test_singular_raises_as_numpy():
    a = np.zeros((3, 3))
    with pytest.raises(np.linalg.LinAlgError):
        _linalg.inv(a)
    with pytest.raises(np.linalg.LinAlgError):
        _linalg.solve(a, np.ones(3))
