"""Road inputs: the paper's bump, the random-road PSD, ISO 8608 classes and synthesis."""

import math

import numpy as np
import pytest
from scipy.integrate import quad

from model import ISO8608_CLASSES, Bump, RandomRoad, RoadProfile
from model.road import ISO8608_N0, iso8608_spatial_psd


# ---------------------------------------------------------------------------- bump
def test_bump_defaults_are_the_papers():
    bump = Bump()
    assert bump.half_height == 0.035 and bump.length == 0.8 and bump.start == 0.5
    assert bump.speed == pytest.approx(3.08 / 3.6)  # 3.08 km/h (NOTES.md)
    assert bump.duration == pytest.approx(0.93506, abs=1e-5)
    assert bump.end == pytest.approx(0.5 + 0.93506, abs=1e-5)
    assert bump.omega == pytest.approx(6.7195, abs=1e-4)


def test_bump_shape():
    bump = Bump(half_height=0.05, length=1.2, speed=2.0, start=0.3)
    t = np.array([0.0, 0.29, 0.3, 0.3 + 0.15, 0.3 + 0.3, 0.3 + 0.45, 0.9, 0.91, 5.0])
    x = bump.displacement(t)
    np.testing.assert_allclose(x, [0, 0, 0, 0.05, 0.10, 0.05, 0, 0, 0], atol=1e-15)
    assert bump.displacement(0.6) == pytest.approx(0.1)  # peak 2a at mid-bump


def test_bump_velocity_is_the_derivative():
    bump = Bump()
    t = np.linspace(0.0, 2.0, 4001)
    h = 1e-6
    numeric = (bump.displacement(t + h) - bump.displacement(t - h)) / (2 * h)
    np.testing.assert_allclose(bump.velocity(t), numeric, atol=1e-6)  # FD error at t0
    assert bump.velocity(bump.start) == 0 and abs(bump.velocity(bump.end)) < 1e-15


@pytest.mark.parametrize("name", ["length", "speed", "half_height"])
@pytest.mark.parametrize("value", [0.0, -1.0, math.nan, math.inf])
def test_bad_bump_rejected_naming_the_parameter(name, value):
    with pytest.raises(ValueError, match=name):
        Bump(**{name: value})


def test_negative_start_rejected():
    with pytest.raises(ValueError, match="start"):
        Bump(start=-0.1)


# ---------------------------------------------------------------------------- random road
def test_random_road_defaults_and_psd():
    road = RandomRoad()
    assert (road.G, road.n, road.speed, road.f_min, road.f_max) == (5e-6, 2.5, 20.0, 0.25, 20.0)
    f = np.array([0.25, 1.0, 10.0])
    np.testing.assert_allclose(road.psd(f), 5e-6 * 20.0**1.5 / f**2.5, rtol=1e-15)
    with pytest.raises(ValueError, match="f > 0"):
        road.psd([0.0, 1.0])


@pytest.mark.parametrize("n", [0.5, 2.0, 2.5, 3.3])
def test_variance_is_the_band_integral(n):
    road = RandomRoad(n=n, f_min=0.3, f_max=17.0)
    expected, _ = quad(road.psd, 0.3, 17.0, epsrel=1e-12, limit=200)
    assert road.variance == pytest.approx(expected, rel=1e-10, abs=0)
    assert road.rms == pytest.approx(math.sqrt(expected), rel=1e-10, abs=0)


@pytest.mark.parametrize("n", [1.0, 1.0 + 1e-9, 1.0 - 1e-7])
def test_variance_near_n_equal_one_is_continuous(n):
    # At n = 1 the integral is G ln(f_max / f_min); close to it, no cancellation.
    road = RandomRoad(n=n, f_min=0.3, f_max=17.0)
    log_form = 5e-6 * 20.0 ** (n - 1) * math.log(17.0 / 0.3)
    assert road.variance == pytest.approx(log_form, rel=5 * abs(n - 1) * math.log(60) + 1e-15)


def test_paper_road_rms():
    # G V^(n-1) (f_min^(1-n) - f_max^(1-n)) / (n - 1), by hand for the paper's numbers.
    variance = 5e-6 * 20**1.5 * (0.25**-1.5 - 20**-1.5) / 1.5
    assert RandomRoad().variance == pytest.approx(variance, rel=1e-14)
    assert RandomRoad().rms == pytest.approx(0.048804, abs=1e-6)


@pytest.mark.parametrize("f_min, f_max", [(20.0, 5.0), (5.0, 5.0)])
def test_empty_band_rejected_naming_both_ends(f_min, f_max):
    with pytest.raises(ValueError, match="f_min.*f_max"):
        RandomRoad(f_min=f_min, f_max=f_max)
    road = RandomRoad()
    road.f_min = f_min  # each end is valid alone; the pair is checked where it is used
    road.f_max = f_max
    with pytest.raises(ValueError, match="f_min.*f_max"):
        _ = road.variance
    with pytest.raises(ValueError, match="f_min.*f_max"):
        road.profile(10.0, 100.0, seed=0)


@pytest.mark.parametrize("name", ["G", "n", "speed", "f_min", "f_max"])
@pytest.mark.parametrize("value", [0.0, -2.0, math.nan])
def test_bad_road_rejected_naming_the_parameter(name, value):
    with pytest.raises(ValueError, match=name):
        RandomRoad(**{name: value})


# ---------------------------------------------------------------------------- ISO 8608
def test_iso8608_table_is_the_geometric_mean():
    expected = {"A": 16, "B": 64, "C": 256, "D": 1024, "E": 4096, "F": 16384, "G": 65536,
                "H": 262144}
    assert tuple(ISO8608_CLASSES) == tuple("ABCDEFGH")
    for letter, value in expected.items():
        assert ISO8608_CLASSES[letter] == pytest.approx(value * 1e-6, rel=1e-15)
    assert ISO8608_N0 == 0.1


@pytest.mark.parametrize("letter", list("ABCDEFGH"))
@pytest.mark.parametrize("speed", [5.0, 20.0, 27.8])
def test_iso8608_temporal_psd_is_the_spatial_psd_at_speed(letter, speed):
    road = RandomRoad.iso8608(letter, speed=speed)
    assert road.n == 2.0 and road.speed == speed
    f = np.geomspace(0.1, 50.0, 9)
    # A road seen at speed V: n = f / V (cycles/m), S(f) df = G_d(n) dn, so S = G_d(f/V) / V.
    gd_n0 = ISO8608_CLASSES[letter]
    spatial = gd_n0 * ((f / speed) / 0.1) ** -2
    np.testing.assert_allclose(road.psd(f), spatial / speed, rtol=1e-13)
    np.testing.assert_allclose(iso8608_spatial_psd(f / speed, gd_n0), spatial, rtol=1e-13)


def test_iso8608_class_c_value_and_band_passthrough():
    road = RandomRoad.iso8608("c", speed=20.0, f_min=0.5, f_max=30.0)
    assert road.G == pytest.approx(256e-6 * 0.01, rel=1e-14)
    # S(1 Hz) = 256e-6 m^3 * (0.05 / 0.1)^-2 / 20 m/s
    assert road.psd(1.0) == pytest.approx(256e-6 * 4 / 20, rel=1e-14)
    assert (road.f_min, road.f_max) == (0.5, 30.0)
    with pytest.raises(ValueError, match="Z"):
        RandomRoad.iso8608("Z")


# ---------------------------------------------------------------------------- synthesis
def test_profile_variance_equals_the_band_variance():
    road = RandomRoad()
    profile = road.profile(200.0, 100.0, seed=7)
    assert isinstance(profile, RoadProfile)
    assert profile.t.size == 20000 and profile.t[1] == pytest.approx(0.01)
    assert np.mean(profile.x) == pytest.approx(0.0, abs=1e-15)
    assert np.var(profile.x) == pytest.approx(road.variance, rel=1e-9)


def test_profile_psd_matches_the_road_psd_over_the_band():
    road = RandomRoad.iso8608("D", speed=15.0, f_min=0.5, f_max=12.0)
    duration, fs = 100.0, 64.0
    x = road.profile(duration, fs, seed=np.random.default_rng(11)).x
    spectrum = np.fft.rfft(x)
    f = np.fft.rfftfreq(x.size, 1 / fs)
    df = f[1]
    one_sided = 2 * np.abs(spectrum / x.size) ** 2 / df  # periodogram, m^2/Hz
    inside = (f > road.f_min + df) & (f < road.f_max - df)
    # Each bin carries the PSD's exact power over its width: within the bin-averaging error.
    np.testing.assert_allclose(one_sided[inside], road.psd(f[inside]), rtol=2e-3)
    outside = (f < road.f_min - df) | (f > road.f_max + df)
    assert np.max(one_sided[outside]) < 1e-20


def test_profile_is_gaussian_enough():
    x = RandomRoad().profile(400.0, 50.0, seed=3).x
    z = x / np.std(x)
    kurtosis = np.mean(z**4)
    assert abs(kurtosis - 3.0) < 0.3  # a few hundred bins dominate; Gaussian kurtosis is 3


def test_profile_seeding():
    road = RandomRoad()
    a = road.profile(20.0, 100.0, seed=5).x
    np.testing.assert_array_equal(a, road.profile(20.0, 100.0, seed=5).x)
    np.testing.assert_array_equal(
        a, road.profile(20.0, 100.0, seed=np.random.default_rng(5)).x
    )
    assert not np.allclose(a, road.profile(20.0, 100.0, seed=6).x)


def test_profile_rejects_undersampling_and_bad_duration():
    road = RandomRoad()
    with pytest.raises(ValueError, match="fs"):
        road.profile(10.0, 30.0, seed=0)
    with pytest.raises(ValueError, match="duration"):
        road.profile(0.0, 100.0, seed=0)


def test_road_profile_validation():
    with pytest.raises(ValueError, match="increasing"):
        RoadProfile(t=np.array([0.0, 0.0, 1.0]), x=np.zeros(3))
    with pytest.raises(ValueError, match="same length"):
        RoadProfile(t=np.arange(3.0), x=np.zeros(2))
    with pytest.raises(ValueError, match="finite"):
        RoadProfile(t=np.arange(3.0), x=np.array([0.0, np.nan, 0.0]))
    profile = RoadProfile(t=[0.0, 1.0, 3.0], x=[0.0, 1.0, 0.0])
    assert profile.duration == 3.0 and profile.t.dtype == float
