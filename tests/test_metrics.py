import math

import numpy as np
import pytest

from sourceseek.core.errors import ParameterError
from sourceseek.numeric.metrics import final_distance, settling_time


def test_first_entry_and_settle_differ_on_an_overshoot():
    t = np.linspace(0, 10, 1001)
    d = 10 * np.exp(-t) * np.abs(np.cos(2 * t)) + 0.5 * np.exp(-t) * (t < 3)
    z1, z2 = d, 0 * d
    first = settling_time(t, z1, z2, definition="first_entry")
    settle = settling_time(t, z1, z2, definition="settle")
    assert first < settle
    assert d[np.searchsorted(t, first)] <= 0.2 * d[0] + 0.2


def test_exponential_decay_has_the_analytic_settling_time():
    t = np.linspace(0, 10, 2001)
    z1, z2 = 3 * np.exp(-0.5 * t), 4 * np.exp(-0.5 * t)
    exact = math.log(5) / 0.5
    assert abs(settling_time(t, z1, z2) - exact) < 1e-4
    assert abs(settling_time(t, z1, z2, definition="settle") - exact) < 1e-4


def test_not_settled_is_nan_and_bad_input():
    t = np.linspace(0, 1, 5)
    assert math.isnan(settling_time(t, np.ones(5), np.zeros(5)))
    with pytest.raises(ParameterError):
        settling_time(t, np.ones(4), np.zeros(5))
    with pytest.raises(ParameterError):
        settling_time(t, np.ones(5), np.zeros(5), definition="soon")
    assert final_distance([3, 3], [0, 4]) == 5.0
