"""SmoothTimeLaw: continuous acceleration, constant-jerk ends, consistent sampling."""

from __future__ import annotations

import numpy as np
import pytest
from robot_path.smooth_time_law import SmoothTimeLaw


def _law(N: int = 40) -> SmoothTimeLaw:
    """A consistent profile: a(s) at the nodes, b from b_(k+1) = b_k + ds (a_k + a_(k+1))."""
    s = np.linspace(0, 1, N + 1)
    ds = s[1]
    a = np.zeros(N + 1)
    a[1:N] = 3.0 * np.cos(np.linspace(0, np.pi, N - 1))
    b = np.zeros(N + 1)
    b[1] = 1.5 * ds * a[1]
    for k in range(1, N - 1):
        b[k + 1] = b[k] + ds * (a[k] + a[k + 1])
    a[N - 1] = -b[N - 1] / (1.5 * ds)
    return SmoothTimeLaw.from_nodes(s, b, a)


def test_sampling_is_consistent_and_smooth():
    law = _law()
    t = np.linspace(0, law.duration, 40001)
    s, sd, sdd = law.evaluate(t)
    assert s[0] == 0 and s[-1] == pytest.approx(1.0, abs=1e-12)
    assert np.all(np.diff(s) >= 0)
    b, a = law.state_at(s)
    np.testing.assert_allclose(sd, np.sqrt(b), atol=1e-9)
    np.testing.assert_allclose(sdd, a, atol=1e-7)
    # numerical derivatives agree with sd and sdd; sdd has no steps
    np.testing.assert_allclose(np.gradient(s, t)[1:-1], sd[1:-1], atol=1e-6)
    assert np.max(np.abs(np.diff(sdd))) < 2e-3
    # the grid times are hit: s(t_k) = s_k
    np.testing.assert_allclose(law.evaluate(law.t)[0], law.s, atol=1e-12)


def test_constant_jerk_from_and_to_rest():
    law = _law()
    h = law.t[1]
    assert h == pytest.approx(3 * law.s[1] / np.sqrt(law.b[1]))
    j = 6 * law.s[1] / h ** 3
    t = np.linspace(0, h, 7)
    s, sd, sdd = law.evaluate(t)
    np.testing.assert_allclose(sd, j * t ** 2 / 2, atol=1e-12)
    np.testing.assert_allclose(s, j * t ** 3 / 6, atol=1e-14)
    np.testing.assert_allclose(sdd, j * t, atol=1e-12)
    assert law.a[0] == law.a[-1] == 0 and law.b[0] == law.b[-1] == 0
    assert law.evaluate(np.array([law.duration]))[2][0] == pytest.approx(0.0, abs=1e-12)


def test_bad_profiles_are_refused():
    s = np.linspace(0, 1, 6)
    with pytest.raises(ValueError, match="zero at interior grid point 2"):
        SmoothTimeLaw.from_nodes(s, np.array([0, 1, 0, 1, 1, 0.0]), np.zeros(6))
    with pytest.raises(ValueError, match="N >= 3"):
        SmoothTimeLaw.from_nodes(s[:3], np.zeros(3), np.zeros(3))
