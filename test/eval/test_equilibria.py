"""The analytic equilibria (gib_ros.eval.equilibria): volumes, slopes and the formulas."""
import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from gib_ros.core.container import Container, regular_polygon
from gib_ros.eval import equilibria as eq

THETA = 40.0
T = math.tan(math.radians(THETA))


def round_pan(n=128, radius=0.13):
    return Container.build(regular_polygon(radius, 128), 0.05, 2.0 * radius / n)


def square(n=100, half=0.1):
    return Container.build([[-half, -half], [half, -half], [half, half], [-half, half]],
                           0.05, 2.0 * half / n)


def vol(cont, h):
    return float(h.sum()) * cont.resolution ** 2


def radial_slope(cont, h, r_lo, r_hi):
    """Least-squares slope dh/dr of the cells whose centre lies in [r_lo, r_hi]."""
    X, Y = cont.grid_xy()
    r = np.hypot(X - cont.centre[0], Y - cont.centre[1])
    sel = cont.mask & (r > r_lo) & (r < r_hi)
    return float(np.polyfit(r[sel], h[sel], 1)[0])


@settings(max_examples=20, deadline=None)
@given(volume=st.floats(1e-6, 4e-5), angle=st.floats(25, 50))
def test_cone_holds_its_volume_and_apex(volume, angle):
    cont = round_pan(96)
    h = eq.cone(cont, volume, angle)
    assert vol(cont, h) == pytest.approx(volume, rel=2e-3)
    apex = (3.0 * volume * math.tan(math.radians(angle)) ** 2 / math.pi) ** (1.0 / 3.0)
    assert h.max() <= apex
    # the apex lies on a cell corner here: the top cell averages H - t r over r up to dx sqrt 2
    assert h.max() > apex - cont.resolution * math.tan(math.radians(angle))


def test_cone_slope_is_the_angle_of_repose():
    cont = round_pan(128)
    h = eq.cone(cont, 2e-5, THETA)
    apex = h.max()
    # cell averages of a cone sit slightly below it near the apex (r is convex): 0.5 %
    assert radial_slope(cont, h, 0.2 * apex / T, 0.8 * apex / T) == pytest.approx(-T, rel=5e-3)


@pytest.mark.parametrize("aspect", [0.3, 1.0, 3.0])
def test_cylinder_equilibrium_holds_the_column_volume(aspect):
    cont = round_pan(128)
    H = 0.03
    R = H / aspect
    column = eq.column(cont, R, H)
    assert vol(cont, column) == pytest.approx(math.pi * R * R * H, rel=2e-3)
    settled = eq.cylinder(cont, R, H, THETA)
    assert vol(cont, settled) == pytest.approx(vol(cont, column), rel=2e-3)
    r1, r2 = eq.cylinder_foot_radius(R, H, THETA)
    assert r2 > R
    if H <= math.sqrt(3.0) * R * T:
        assert r1 > 0.0 and r2 - r1 == pytest.approx(H / T)
        assert settled.max() == pytest.approx(H)          # the plateau keeps its height
    else:
        assert r1 == 0.0 and settled.max() < H           # a full cone, lower than H
    assert radial_slope(cont, settled, r1 + 0.2 * (r2 - r1), r2 - 0.2 * (r2 - r1)) == \
        pytest.approx(-T, rel=5e-3)


def test_cylinder_is_continuous_where_the_plateau_vanishes():
    R, t = 0.02, T
    H = math.sqrt(3.0) * R * t
    below = eq.cylinder_foot_radius(R, H * (1 - 1e-9), THETA)
    above = eq.cylinder_foot_radius(R, H * (1 + 1e-9), THETA)
    assert below[0] == pytest.approx(0.0, abs=1e-9)
    assert below[1] == pytest.approx(above[1], rel=1e-6)


def test_cylinder_volume_formula_by_quadrature():
    """pi t (r2^3 - r1^3) / 3 = pi R^2 H, checked by integrating the profile numerically."""
    for aspect in (0.2, 0.5, 1.0, 1.4):
        H = 0.03
        R = H / aspect
        r1, r2 = eq.cylinder_foot_radius(R, H, THETA)
        r = np.linspace(0.0, r2, 200_001)
        prof = np.minimum(H, (r2 - r) * T)
        assert np.trapezoid(2 * math.pi * r * prof, r) == pytest.approx(math.pi * R * R * H,
                                                                        rel=1e-8)


@pytest.mark.parametrize("normal", [(1.0, 0.0), (0.0, -1.0), (1.0, 1.0)])
def test_cliff_ramp_keeps_the_layer_volume_and_runs_at_theta(normal):
    cont = square(100)
    H = 0.03
    layer = eq.layer(cont, H, normal)
    ramp = eq.cliff(cont, H, THETA, normal)
    # sub-points that fall on the cliff line count as bare: 0.1 % on the diagonal
    assert vol(cont, ramp) == pytest.approx(vol(cont, layer), rel=2e-3)
    # along the normal through the centre the ramp falls at tan(theta), from H to 0
    X, Y = cont.grid_xy()
    n = np.array(normal) / np.hypot(*normal)
    s = X * n[0] + Y * n[1]
    mid = cont.mask & (np.abs(s) < 0.3 * H / T)
    assert np.polyfit(s[mid], ramp[mid], 1)[0] == pytest.approx(-T, rel=1e-6)
    assert ramp[cont.mask & (s < -H / T)].min() == pytest.approx(H)
    assert ramp[cont.mask & (s > H / T)].max() == 0.0


def test_shapes_that_reach_the_wall_are_refused():
    cont = round_pan(64, 0.05)
    with pytest.raises(ValueError, match="volume"):
        eq.cone(cont, 1e-3, THETA)
    with pytest.raises(ValueError, match="radius"):
        eq.cylinder(cont, 0.045, 0.03, THETA)
    with pytest.raises(ValueError, match="angle_deg"):
        eq.cone(cont, 1e-6, 95.0)
    with pytest.raises(ValueError, match="samples"):
        eq.cone(cont, 1e-6, THETA, samples=0)
    with pytest.raises(ValueError, match="normal"):
        eq.cliff(cont, 0.01, THETA, (0.0, 0.0))


def test_cell_averages_are_zero_outside_and_converge_with_samples():
    cont = round_pan(64)
    a = eq.cylinder(cont, 0.03, 0.03, THETA, samples=4)
    b = eq.cylinder(cont, 0.03, 0.03, THETA, samples=16)
    assert np.all(a[~cont.mask] == 0.0)
    assert np.abs(a - b).sum() / b.sum() < 2e-3
