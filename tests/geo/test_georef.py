"""The georeference: which way the affine goes, row flips, exact round trips."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from geo.georef import Georeference, metres_per_unit, transform_xy, utm_crs_for

G = Georeference(crs="EPSG:32615", origin=(500000.0, 4000000.0), width_m=200.0, height_m=100.0, shape=(10, 20))


def test_domain_origin_is_lower_left_and_axes_point_east_north() -> None:
    np.testing.assert_array_equal(G.domain_to_crs([[0.0, 0.0]]), [[500000.0, 4000000.0]])
    np.testing.assert_array_equal(G.domain_to_crs([[10.0, 0.0]]), [[500010.0, 4000000.0]])  # x east
    np.testing.assert_array_equal(G.domain_to_crs([[0.0, 10.0]]), [[500000.0, 4000010.0]])  # y north


def test_grid_transform_goes_pixel_to_crs_with_row_0_north() -> None:
    t = G.grid_transform
    assert t @ (0, 0) == (500000.0, 4000100.0)  # top-left corner of the raster = north-west
    assert t @ (20, 10) == (500200.0, 4000000.0)  # bottom-right = south-east
    assert G.cell_size_m == (10.0, 10.0)


def test_grid_flip_puts_planner_row_0_at_the_bottom() -> None:
    grid = np.zeros((10, 20))
    grid[0, 0] = 1.0  # planner: south-west cell
    raster = G.grid_to_raster(grid)
    assert raster[9, 0] == 1.0  # raster: last row is the south
    np.testing.assert_array_equal(G.raster_to_grid(raster), grid)


def test_wgs84_round_trip_is_exact_to_a_micrometre() -> None:
    xy = np.array([[0.0, 0.0], [200.0, 100.0], [123.456, 78.9]])
    ll = G.domain_to_wgs84(xy)
    assert np.all((ll[:, 0] > -93.01) & (ll[:, 0] < -92.99))
    np.testing.assert_allclose(G.wgs84_to_domain(ll), xy, atol=1e-6)


@settings(max_examples=50, deadline=None, derandomize=True)
@given(st.floats(0, 200), st.floats(0, 100))
def test_crs_round_trip_property(x: float, y: float) -> None:
    back = G.crs_to_domain(G.domain_to_crs(np.array([x, y])))
    assert back[0] == pytest.approx(x, abs=1e-9) and back[1] == pytest.approx(y, abs=1e-9)


def test_feet_crs_scales_to_metres() -> None:
    f = metres_per_unit("EPSG:2236")  # NAD83 / Florida East (ftUS)
    assert f == pytest.approx(0.3048006, rel=1e-6)
    g = Georeference(crs="EPSG:2236", origin=(0.0, 0.0), width_m=f * 100, height_m=f * 100, shape=(2, 2), unit_m=f)
    np.testing.assert_allclose(g.domain_to_crs([[f * 100, 0.0]]), [[100.0, 0.0]])


def test_utm_zone_choice() -> None:
    assert utm_crs_for(-156.67, 20.88) == "EPSG:32604"  # Lahaina, zone 4N
    assert utm_crs_for(-77.05, 38.81) == "EPSG:32618"
    assert utm_crs_for(151.2, -33.9) == "EPSG:32756"  # southern hemisphere


def test_transform_xy_lon_first() -> None:
    xy = transform_xy("EPSG:4326", "EPSG:32615", [[-93.0, 0.0]])
    np.testing.assert_allclose(xy, [[500000.0, 0.0]], atol=1e-6)
