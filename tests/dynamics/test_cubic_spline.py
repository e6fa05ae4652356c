"""The not-a-knot cubic spline of the term samples: scipy's to round-off."""

import numpy as np
import pytest
from scipy.interpolate import CubicSpline

from flexmm.dynamics import cubic_spline
from flexmm.dynamics.cubic_spline import not_a_knot_coefficients


def test_not_a_knot_coefficients_are_scipys_spline():
    rng = np.random.default_rng(3)
    x = np.sort(rng.uniform(0, 2, 9))
    y = rng.standard_normal((9, 5))
    ours = not_a_knot_coefficients(x, y)
    theirs = np.moveaxis(CubicSpline(x, y, axis=0).c, 0, 1)
    assert np.abs(ours - theirs).max() < 1e-11 * np.abs(theirs).max()


@pytest.mark.parametrize("knots", [4, 5, 9, 60, 250])
def test_the_spline_slopes_are_scipys_at_every_knot(knots):
    """The compiled elimination, the NumPy dense map and the banded solve give scipy's
    not-a-knot slopes on uneven knots, over more columns than one block."""
    rng = np.random.default_rng(knots)
    x = np.cumsum(rng.uniform(0.2, 1.0, knots))
    y = 5.0 + rng.standard_normal((knots, 700))
    theirs = CubicSpline(x, y, axis=0)(x[1:-1], 1)
    scale = np.abs(theirs).max()
    ours = cubic_spline.not_a_knot_slopes(x, y, (1, knots - 2))
    assert np.abs(ours - theirs).max() < 1e-12 * scale
    banded = cubic_spline._banded_slopes(x, y, (1, knots - 2))
    dense = cubic_spline._slope_map(x)[1:-1] @ y
    assert np.abs(banded - theirs).max() < 1e-12 * scale
    assert np.abs(dense - theirs).max() < 1e-12 * scale


def test_the_compiled_spline_slopes_are_built_and_refuse_bad_knots():
    """CI runs the compiled slopes (pip install builds them); they check their inputs."""
    import _flexmm_spline

    assert cubic_spline._compiled_slopes is not None
    y, out = np.zeros((5, 3)), np.empty((5, 3))
    with pytest.raises(ValueError, match="increase"):
        _flexmm_spline.not_a_knot_slopes(np.array([0.0, 1.0, 1.0, 2.0, 3.0]), y, 0, 4, out)
    with pytest.raises(ValueError, match="m >= 4"):
        _flexmm_spline.not_a_knot_slopes(np.arange(3.0), y[:3], 0, 2, out[:3])
    with pytest.raises(ValueError, match="output shape"):
        _flexmm_spline.not_a_knot_slopes(np.arange(5.0), y, 1, 4, out)
