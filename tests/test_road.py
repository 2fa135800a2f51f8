"""Road models: ISO 8608 intensities, profiles and their sampling contract."""

import math

import numpy as np
import pytest

from suspension_preview.core.road import (ISO_8608_ROUGHNESS, BumpRoad, MeasuredRoad, ProfileEndError, RandomRoad,
                                     road_rate_intensity)


def test_iso_classes():
    assert ISO_8608_ROUGHNESS["C"] == pytest.approx(256e-6, rel=1e-15)
    assert [ISO_8608_ROUGHNESS[c] / 1e-6 for c in "ABCDEFGH"] == pytest.approx(
        [16, 64, 256, 1024, 4096, 16384, 65536, 262144], rel=1e-15)


def test_road_rate_intensity_is_the_one_sided_velocity_psd_over_two():
    """Gd(n) = Gd(n0)(n/n0)^-2 gives a one-sided rate PSD in Hz of (2 pi n0)^2 Gd(n0) v; a white
    noise of intensity Rw has one-sided PSD 2 Rw."""
    gd, v = 256e-6, 20.0
    assert 2 * road_rate_intensity(gd, v) == pytest.approx((2 * math.pi * 0.1) ** 2 * gd * v, rel=1e-14)


def test_random_road_statistics_and_prefix():
    """Sample variance of 200000 draws within 5 standard errors of Rw/Ts (chi-square, ~1 - 6e-7)."""
    road = RandomRoad(256e-6, 20.0, seed=5)
    rates = road.rates(0.01, 200000)
    var = road_rate_intensity(256e-6, 20.0) / 0.01
    assert abs(rates.var() - var) <= 5 * var * math.sqrt(2 / rates.size)
    np.testing.assert_array_equal(road.rates(0.01, 1000), rates[:1000])
    heights, r = road.samples(0.01, 100)
    np.testing.assert_allclose(np.diff(heights), 0.01 * r, rtol=1e-12, atol=1e-15)


def test_bump_is_eq53():
    bump = BumpRoad(height=0.1, length=5.0, speed=10.0, start=1.0)
    t = np.array([0.0, 1.0, 1.125, 1.25, 1.375, 1.5, 2.0])  # 5 m at 10 m/s: 0.5 s long
    np.testing.assert_allclose(bump.height_at(t), [0, 0, 0.05, 0.1, 0.05, 0, 0], atol=1e-15)
    heights, rates = bump.samples(0.01, 300)
    assert heights.max() == pytest.approx(0.1, rel=1e-12)
    np.testing.assert_allclose(heights[:-1] + 0.01 * rates, heights[1:], atol=1e-15)


def test_measured_profile_from_csv(tmp_path):
    path = tmp_path / "p.csv"
    path.write_text("distance_m,height_m\n0,0\n10,0.02\n20,0\n")
    road = MeasuredRoad.from_csv(path, speed=10.0)
    heights, rates = road.samples(0.5, 4)
    np.testing.assert_allclose(heights, [0, 0.01, 0.02, 0.01, 0.0], atol=1e-15)
    np.testing.assert_allclose(rates, [0.02, 0.02, -0.02, -0.02], atol=1e-14)
    with pytest.raises(ProfileEndError, match=r"ends at 20\.0 m, the run needs 25\.0 m"):
        road.samples(0.5, 5)


@pytest.mark.parametrize("text, message", [
    ("0,0\n", r"at least 2 rows"),
    ("0,0\n1,x\n", r"row 2 must be two numbers"),
    ("0,0\n2,1\n1,0\n", r"distance must increase strictly, row 3 has 1\.0 after 2\.0"),
    ("0,0\n1,1e300\n", r"heights must lie within \+-10 m, data row 2 has 1e\+300 m"),
    ("-1e308,0\n1e308,0.01\n", r"distances must lie within \+-1e\+09 m, data row 1 has -1e\+308 m"),
    ("0,0\n1e300,0.01\n", r"distances must lie within \+-1e\+09 m, data row 2 has 1e\+300 m"),
])
def test_bad_profile_file(tmp_path, text, message):
    path = tmp_path / "p.csv"
    path.write_text(text)
    with pytest.raises(ValueError, match=message):
        MeasuredRoad.from_csv(path, 20.0)
