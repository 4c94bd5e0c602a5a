"""robot_path.cubic_spline: scipy's natural CubicSpline, to rounding, without importing scipy."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from robot_path.cubic_spline import NaturalCubicSpline
from scipy.interpolate import CubicSpline


@pytest.mark.parametrize("k", [2, 3, 5, 12])
def test_equals_scipys_natural_spline_and_its_derivatives(k):
    rng = np.random.default_rng(k)
    x = np.concatenate([[0.0], np.sort(rng.uniform(0.05, 0.95, k - 2)), [1.0]])
    y = rng.normal(size=(k, 6))
    ours, ref = NaturalCubicSpline(x, y), CubicSpline(x, y, bc_type="natural", axis=0)
    s = np.concatenate([np.linspace(0.0, 1.0, 2001), x])  # the knots themselves included
    for nu in (0, 1, 2):
        want = ref(s, nu)
        assert ours(s, nu).shape == want.shape == (s.size, 6)
        np.testing.assert_allclose(ours(s, nu), want, rtol=0, atol=1e-13 * (1 + abs(want).max()))
    np.testing.assert_allclose(ours(x), y, rtol=0, atol=1e-12)  # through the points
    np.testing.assert_allclose(ours(x[[0, -1]], 2), 0.0, atol=1e-12)  # natural ends
    # unsorted, 2-D and scalar points, outside [x_0, x_(K-1)] too (the end pieces extend),
    # and all three orders at once
    odd = rng.uniform(-0.3, 1.3, size=(7, 5))
    for nu in (0, 1, 2):
        want = ref(odd, nu)
        np.testing.assert_allclose(ours(odd, nu), want, rtol=0, atol=1e-12 * (1 + abs(want).max()))
    np.testing.assert_allclose(ours(0.3), ref(0.3), rtol=0, atol=1e-13)
    assert ours(0.3).shape == (6,)
    for got, nu in zip(ours.orders(odd), (0, 1, 2)):
        np.testing.assert_array_equal(got, ours(odd, nu))
    assert np.isnan(ours(np.array([0.2, np.nan, 0.1]))[1]).all()


def test_bad_input_is_refused():
    with pytest.raises(ValueError, match="strictly increasing"):
        NaturalCubicSpline([0.0, 0.5, 0.5, 1.0], np.zeros((4, 2)))
    with pytest.raises(ValueError, match=r"need x \(K>=2,\)"):
        NaturalCubicSpline([0.0], np.zeros((1, 2)))
    with pytest.raises(ValueError, match="derivative order"):
        NaturalCubicSpline([0.0, 1.0], np.zeros((2, 2)))(0.5, 3)


def test_a_path_imports_no_scipy_until_it_projects():
    code = ("import sys; import numpy as np; from robot_path.path import JointPath; "
            "p = JointPath(np.array([[0.0, 0.0], [1.0, 0.5], [0.5, 1.0]])); p.q(0.5); "
            "p.ddq(np.linspace(0, 1, 5)); print('scipy' in sys.modules); "
            "p.progress(p.q(np.array([0.25]))); print('scipy.spatial' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "True"]
