"""QuarterCar: parameters, presets, modal quantities and state space against closed forms."""

import math

import numpy as np
import pytest

from model import GRAVITY, QuarterCar, StateSpace

PSO = {"mb": 4450.0, "mw": 550.0, "ks": 123807.0, "cs": 21053.0, "kt": 1997216.0}
GA = {"mb": 4450.0, "mw": 550.0, "ks": 622180.0, "cs": 26582.0, "kt": 1705449.0}


def characteristic_polynomial(mb, mw, ks, cs, kt):
    """det(s^2 M + s C + K) / (mb mw), highest power first (closed form, by hand)."""
    return np.array(
        [1.0, cs * (mb + mw), ks * (mb + mw) + kt * mb, cs * kt, ks * kt]
    ) / np.array([1.0, mb * mw, mb * mw, mb * mw, mb * mw])


def test_default_design_is_the_paper_pso_design():
    car = QuarterCar()
    assert {k: getattr(car, k) for k in PSO} == PSO
    assert car.design == {"kt": 1997216.0, "ks": 123807.0, "cs": 21053.0}


@pytest.mark.parametrize("name, values", [("paper_pso", PSO), ("sun2007_ga", GA)])
def test_presets_hold_table_2(name, values):
    car = QuarterCar.preset(name)
    assert {k: getattr(car, k) for k in values} == values
    assert name in QuarterCar.PRESETS


def test_preset_overrides_and_unknown_name():
    assert QuarterCar.preset("sun2007_ga", cs=1e4).cs == 1e4
    with pytest.raises(ValueError, match="nope"):
        QuarterCar.preset("nope")


def test_from_design_round_trip():
    car = QuarterCar.from_design({"kt": 2e6, "ks": 3e5, "cs": 2e4}, mb=4000.0, mw=500.0)
    assert (car.kt, car.ks, car.cs, car.mb, car.mw) == (2e6, 3e5, 2e4, 4000.0, 500.0)
    assert QuarterCar.from_design(car.design, mb=4000.0, mw=500.0).design == car.design
    with pytest.raises(ValueError, match="cs"):
        QuarterCar.from_design({"kt": 2e6, "ks": 3e5})


@pytest.mark.parametrize(
    "name, value",
    [("mb", -1.0), ("mw", 0.0), ("ks", 0.0), ("kt", 0.0), ("kt", -5.0), ("cs", -1.0)],
)
def test_non_physical_values_are_rejected_naming_the_parameter(name, value):
    with pytest.raises(ValueError, match=name):
        QuarterCar(**{name: value})
    car = QuarterCar()
    with pytest.raises(ValueError, match=name):
        setattr(car, name, value)
    assert getattr(car, name) == PSO[name]  # a rejected value leaves the old one


@pytest.mark.parametrize("name", ["mb", "mw", "ks", "cs", "kt"])
@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_nan_and_inf_are_rejected_naming_the_parameter(name, value):
    with pytest.raises(ValueError, match=rf"\b{name}\b"):
        QuarterCar(**{name: value})


def test_zero_damping_is_allowed():
    assert QuarterCar(cs=0.0).cs == 0.0


def test_softbounds_cover_both_bound_readings():
    p = QuarterCar.param
    assert p.ks.softbounds[0] <= 1e5 and p.ks.softbounds[1] >= 3e6
    assert p.kt.softbounds[0] <= 1e5 and p.kt.softbounds[1] >= 3e6
    assert p.cs.softbounds[0] <= 1e4 and p.cs.softbounds[1] >= 3e5
    for name in ("mb", "mw", "ks", "cs", "kt"):
        assert "N" in p[name].doc or "kg" in p[name].doc  # units stated


def test_static_tyre_load():
    assert GRAVITY == 9.81
    assert QuarterCar().static_tyre_load == pytest.approx(49050.0, rel=1e-15)


def test_unsprung_natural_frequency_of_the_paper_designs():
    # NOTES.md: the paper's constraint is in Hz; its PSO design gives 9.88 Hz.
    assert QuarterCar().unsprung_natural_frequency == pytest.approx(9.8835, abs=1e-4)
    ga = QuarterCar.preset("sun2007_ga")
    expected = math.sqrt((622180 + 1705449) / 550) / (2 * math.pi)
    assert ga.unsprung_natural_frequency == pytest.approx(expected, rel=1e-14)
    assert ga.wheel_hop_frequency == ga.unsprung_natural_frequency


def test_body_natural_frequency_closed_form():
    car = QuarterCar()
    k = 123807 * 1997216 / (123807 + 1997216)
    assert car.body_natural_frequency == pytest.approx(math.sqrt(k / 4450) / (2 * math.pi))


@pytest.mark.parametrize("values", [PSO, GA, {**PSO, "ks": 3e6, "kt": 1e5}])
def test_undamped_eigenvalues_match_the_natural_frequencies(values):
    car = QuarterCar(**{**values, "cs": 0.0})
    mb, mw, ks, kt = car.mb, car.mw, car.ks, car.kt
    # det(K - w^2 M) = 0: mb mw w^4 - (ks mw + (ks + kt) mb) w^2 + ks kt = 0
    w2 = np.sort(np.roots([mb * mw, -(ks * mw + (ks + kt) * mb), ks * kt]).real)
    expected_hz = np.sqrt(w2) / (2 * math.pi)
    np.testing.assert_allclose(car.undamped_natural_frequencies, expected_hz, rtol=1e-12)
    lam = car.eigenvalues
    np.testing.assert_allclose(lam.real, 0.0, atol=1e-9 * np.abs(lam).max())
    np.testing.assert_allclose(np.abs(lam.imag[[0, 2]]) / (2 * math.pi), expected_hz, rtol=1e-10)
    np.testing.assert_allclose(car.damped_frequencies, expected_hz, rtol=1e-10)
    np.testing.assert_allclose(car.damping_ratios, 0.0, atol=1e-12)
    # The decoupled estimates bracket the coupled frequencies (Rayleigh: body below, hop above).
    assert car.body_natural_frequency >= expected_hz[0] * (1 - 1e-12)
    assert car.wheel_hop_frequency <= expected_hz[1] * (1 + 1e-12)


@pytest.mark.parametrize("values", [PSO, GA, {**PSO, "cs": 1e4, "ks": 2e6, "kt": 1.5e6}])
def test_modes_rebuild_the_characteristic_polynomial(values):
    car = QuarterCar(**values)
    zeta, fd = car.damping_ratios, car.damped_frequencies
    omega_n = 2 * math.pi * fd / np.sqrt(1 - zeta**2)
    body = [1.0, 2 * zeta[0] * omega_n[0], omega_n[0] ** 2]
    wheel = [1.0, 2 * zeta[1] * omega_n[1], omega_n[1] ** 2]
    np.testing.assert_allclose(
        np.polymul(body, wheel), characteristic_polynomial(**values), rtol=1e-9
    )
    assert omega_n[0] < omega_n[1]  # body mode first
    assert np.all((zeta > 0) & (zeta < 1))


def test_paper_designs_modal_values():
    pso = QuarterCar()
    np.testing.assert_allclose(pso.damped_frequencies, [0.7569, 9.1631], atol=1e-4)
    np.testing.assert_allclose(pso.damping_ratios, [0.41759, 0.31812], atol=1e-5)


def test_overdamped_mode_is_reported_with_ratio_above_one():
    car = QuarterCar(ks=1e5, cs=3e5, kt=3e6)
    lam = car.eigenvalues
    np.testing.assert_allclose(
        np.poly(lam).real, characteristic_polynomial(4450, 550, 1e5, 3e5, 3e6), rtol=1e-9
    )
    zeta = car.damping_ratios
    overdamped = car.damped_frequencies == 0
    assert overdamped.sum() == 1 and zeta[overdamped][0] > 1


def test_state_space_is_equation_1():
    car = QuarterCar(**GA)
    ss = car.state_space()
    assert isinstance(ss, StateSpace)
    assert ss.states == ("xb", "xw", "vb", "vw")
    assert ss.outputs == ("xb", "xw", "body_acc", "sws", "dtl")
    assert ss.A.shape == (4, 4) and ss.B.shape == (4, 1)
    assert ss.C.shape == (5, 4) and ss.D.shape == (5, 1)
    rng = np.random.default_rng(3)
    for _ in range(5):
        xb, xw, vb, vw, xr = rng.normal(size=5)
        x = np.array([xb, xw, vb, vw])
        dx = ss.A @ x + ss.B[:, 0] * xr
        ab, aw = dx[2], dx[3]
        assert dx[0] == vb and dx[1] == vw
        spring, damper = GA["ks"] * (xb - xw), GA["cs"] * (vb - vw)
        assert GA["mb"] * ab + spring + damper == pytest.approx(0.0, abs=1e-9)
        assert GA["mw"] * aw - spring - damper + GA["kt"] * (xw - xr) == pytest.approx(
            0.0, abs=1e-8
        )
        y = ss.C @ x + ss.D[:, 0] * xr
        np.testing.assert_allclose(
            y, [xb, xw, ab, xb - xw, GA["kt"] * (xw - xr)], rtol=1e-13, atol=1e-9
        )
    assert ss.D[4, 0] == -GA["kt"]
    assert ss.output_index("dtl") == 4
    with pytest.raises(ValueError, match="nope"):
        ss.output_index("nope")


def test_transfer_functions_match_the_state_space():
    car = QuarterCar(**GA)
    ss = car.state_space()
    f = np.array([0.1, 0.8, 1.7, 5.0, 10.0, 19.0])
    h = car.transfer_functions(f)
    rows = {"xb": 0, "xw": 1, "ba": 2, "sws": 3, "dtl": 4}
    for fi, k in zip(f, range(f.size), strict=True):
        s = 2j * math.pi * fi
        g = ss.C @ np.linalg.solve(s * np.eye(4) - ss.A, ss.B)[:, 0] + ss.D[:, 0]
        for key, row in rows.items():
            assert h[key][k] == pytest.approx(g[row], rel=1e-9, abs=1e-9 * abs(g).max())


def test_dc_gains():
    for values in (PSO, GA):
        h = QuarterCar(**values).transfer_functions(np.array([0.0, 1e-6]))
        np.testing.assert_allclose(h["xb"], 1.0, rtol=1e-9)
        np.testing.assert_allclose(h["xw"], 1.0, rtol=1e-9)
        assert h["dtl"][0] == 0 and h["sws"][0] == 0 and h["ba"][0] == 0
        # Low-frequency asymptotes: DTL -> (m_b + m_w) omega^2 (the inertia of the whole
        # quarter car riding the road), SWS -> m_b omega^2 / k_s (spring sag under it).
        omega = 2 * math.pi * 1e-6
        total = values["mb"] + values["mw"]
        assert h["dtl"][1] == pytest.approx(total * omega**2, rel=1e-6)
        assert h["sws"][1] == pytest.approx(values["mb"] * omega**2 / values["ks"], rel=1e-6)
