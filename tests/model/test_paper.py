"""The paper check: each claim's value and tag, under a reading and under the printed text."""

import dataclasses
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from model.paper import (
    CLAIMS,
    CONTRADICTED,
    NOT_REPRODUCED,
    REPRODUCED,
    UNDER_INTERPRETATION,
    CheckStopped,
    Claim,
    Evaluation,
    PaperReading,
    check_paper,
    claim_holds,
    judge,
)
from model.vehicle import QuarterCar


@pytest.fixture(scope="module")
def report():
    """The default reading (km/h, swapped bounds, Table 1 at a = 0.05 m), one swarm."""
    return check_paper(seeds=1)


def test_every_claim_is_judged_once(report):
    assert [r.claim.key for r in report.results] == [c.key for c in CLAIMS]
    assert all(r.tag in (REPRODUCED, UNDER_INTERPRETATION, NOT_REPRODUCED, CONTRADICTED)
               for r in report.results)


def test_a_stopped_check_ends_at_the_first_yes_inside_a_swarm():
    asked, claims_done = [], []

    def should_stop() -> bool:
        asked.append(True)
        return len(asked) >= 1500  # inside the first swarm (2000 iterations)

    with pytest.raises(CheckStopped):
        check_paper(seeds=1, should_stop=should_stop,
                    progress=lambda done, total, key: claims_done.append(key))
    assert len(asked) == 1500  # nothing more was computed after the first "stop"
    assert len(claims_done) < len(CLAIMS)


def test_a_check_never_stopped_gives_the_same_report(report):
    asked = []
    again = check_paper(seeds=1, should_stop=lambda: asked.append(True) or False)
    assert again.results == report.results
    # asked before every claim and after every iteration of both readings' swarms
    assert len(asked) >= len(CLAIMS) + 2 * 2000


def test_bump_reductions_reproduced_under_km_per_hour(report):
    for key, printed in (("bump_ptp_ba_reduction", 57.4), ("bump_ptp_dtl_reduction", 58.3)):
        result = report.by_key(key)
        assert result.ours == pytest.approx(printed, abs=0.1)
        assert result.tag == UNDER_INTERPRETATION
        assert "km/h" in result.interpretations[0]
        assert not result.holds_printed_text


def test_random_road_rms_claims(report):
    ba = report.by_key("random_rms_ba_reduction")
    assert ba.tag == NOT_REPRODUCED
    assert abs(ba.ours - 40.8) > 3.0  # ours is near 47 %, not a rounding away from 40.8
    dtl = report.by_key("random_rms_dtl_reduction")
    assert dtl.ours == pytest.approx(26.1, abs=0.5)


def test_table1_value_needs_the_larger_bump(report):
    result = report.by_key("table1_converged_value")
    assert result.ours == pytest.approx(12.13, rel=2e-3)
    assert result.tag == UNDER_INTERPRETATION
    assert any("0.05" in text for text in result.interpretations)


def test_pso_design_outside_printed_bounds(report):
    result = report.by_key("pso_within_bounds")
    assert result.ours == 0.0  # inside the swapped bounds
    assert not result.holds_printed_text  # k_s = 123,807 < 1.5e6 as printed
    assert result.tag == UNDER_INTERPRETATION


def test_frequency_constraint_claims(report):
    pso = report.by_key("pso_frequency_constraint")
    assert pso.ours == pytest.approx(9.88, abs=0.005)
    assert pso.tag == REPRODUCED
    ga = report.by_key("ga_same_problem")
    assert ga.ours > 10.2
    assert ga.tag == CONTRADICTED


def test_fourth_power_law(report):
    result = report.by_key("damage_fourth_power")
    assert result.ours == pytest.approx(46.41, abs=0.01)
    assert result.tag == REPRODUCED


def test_better_design_than_paper_is_feasible_and_independently_better(report):
    result = report.by_key("table2_is_optimum")
    assert result.tag == CONTRADICTED
    assert result.ours < 0.95 * result.claim.printed  # at least 5 % below Table 2's design
    best = result.design
    car = QuarterCar.from_design(best)
    assert 9.8 <= car.unsprung_natural_frequency <= 10.2
    assert 1e5 <= best["ks"] <= 3e6 and 1.5e6 <= best["kt"] <= 2e6 and 1e4 <= best["cs"] <= 3e5
    ours = independent_max_dtl(best) / 1e3
    paper = independent_max_dtl(QuarterCar.preset("paper_pso").design) / 1e3
    assert ours == pytest.approx(result.ours, rel=5e-4)
    assert paper == pytest.approx(result.claim.printed, rel=5e-4)
    assert ours < paper


def independent_max_dtl(design: dict, a=0.035, d=0.8, speed=3.08 / 3.6, t0=0.5) -> float:
    """max |DTL| (N) by solve_ivp (DOP853), a reference independent of the model."""
    mb, mw = 4450.0, 550.0
    kt, ks, cs = design["kt"], design["ks"], design["cs"]
    omega, t1 = 2 * np.pi * speed / d, t0 + d / speed

    def road(t):
        return a * (1 - np.cos(omega * (t - t0))) if t0 <= t <= t1 else 0.0

    def rhs(t, y):
        xb, xw, vb, vw = y
        fs = ks * (xb - xw) + cs * (vb - vw)
        return [vb, vw, -fs / mb, (fs - kt * (xw - road(t))) / mw]

    peak, y0 = 0.0, np.zeros(4)
    for start, stop in ((t0, t1), (t1, t1 + 6.0)):
        t = np.linspace(start, stop, 20001)
        sol = solve_ivp(rhs, (start, stop), y0, method="DOP853", rtol=1e-10, atol=1e-13,
                        t_eval=t)
        dtl = kt * (sol.y[1] - np.array([road(s) for s in t]))
        peak = max(peak, np.max(np.abs(dtl)))
        y0 = sol.y[:, -1]
    return peak


def test_switching_an_interpretation_changes_the_affected_tags():
    literal_speed = PaperReading(speed_unit="km/s")
    keys = ("bump_ptp_ba_reduction", "random_rms_dtl_reduction")
    claims = tuple(c for c in CLAIMS if c.key in keys)
    report = check_paper(literal_speed, seeds=1, claims=claims)
    assert report.by_key("bump_ptp_ba_reduction").tag == NOT_REPRODUCED
    default = check_paper(seeds=1, claims=claims)
    assert default.by_key("bump_ptp_ba_reduction").tag == UNDER_INTERPRETATION
    # a claim that does not depend on the speed keeps its tag
    assert (report.by_key("random_rms_dtl_reduction").tag
            == default.by_key("random_rms_dtl_reduction").tag)


def test_printed_reading_departs_nowhere():
    assert PaperReading.printed_text().differences() == ()
    assert set(PaperReading().differences()) == {"speed_unit", "bounds", "table1_half_height"}


def test_markdown_lists_every_claim_and_the_reading(report):
    text = report.to_markdown()
    for claim in CLAIMS:
        assert claim.statement.replace("|", "\\|") in text
    assert "km/h" in text and "swapped" in text


# ------------------------------------------------------------------------ comparison rules
def fake_claim(kind: str, printed: float, tolerance: float, ours_reading: float,
               ours_literal: float | None = None, key: str = "fake") -> Claim:
    """A claim whose 'ours' is given: ``ours_reading`` under the default reading, and
    ``ours_literal`` under the printed text (it depends on the speed unit if they differ)."""
    literal = ours_reading if ours_literal is None else ours_literal
    return Claim(
        key=key, section="test", statement="test claim", quantity="q", printed=printed,
        unit="kN", tolerance=tolerance, kind=kind,
        compute=lambda ev: ours_reading if ev.reading.speed_unit == "km/h" else literal,
        depends_on=("speed_unit",) if ours_literal is not None else (),
    )


def judged(claim: Claim):
    reading = Evaluation(PaperReading(), extras={"best": None})
    literal = Evaluation(PaperReading.printed_text(), extras={"best": None})
    return judge(claim, reading, literal)


@pytest.mark.parametrize("kind, printed, tolerance, holding, failing", [
    # a printed value (e.g. a percentage reduction, tolerance in points): both sides fail
    ("value", 57.4, 0.05, (57.36, 57.44), (57.46, 57.34, -57.4)),
    # a bound "at most 10.2": any margin below holds, just above fails
    ("at_most", 10.2, 0.0, (10.2, 9.0, -1e9), (10.2001, 11.0)),
    ("at_least", 0.0, 0.0, (0.0, 1e-9, 5.0), (-1e-9, -3.0)),
    # a minimum: only within the tolerance of the printed value, on both sides
    ("optimum", 12.13, 0.017, (12.13, 12.115, 12.145), (12.11, 150.0, 12.2)),
])
def test_each_kind_has_its_own_rule(kind, printed, tolerance, holding, failing):
    for ours in holding:
        assert claim_holds(fake_claim(kind, printed, tolerance, ours), ours, printed), ours
    for ours in (*failing, math.nan):
        assert not claim_holds(fake_claim(kind, printed, tolerance, ours), ours, printed), ours
    assert not claim_holds(fake_claim(kind, math.nan, tolerance, 1.0), 1.0, math.nan)


def test_a_minimum_far_below_our_optimum_is_not_reproduced():
    """The bug: with our optimum at 150 kN, "12.13 kN is the minimum" was tagged as holding
    (ours >= printed). An unattainable minimum is not reproduced, under any reading."""
    claim = fake_claim("optimum", 12.13, 0.017, ours_reading=150.0, ours_literal=105.0)
    result = judged(claim)
    assert not result.holds and not result.holds_printed_text
    assert result.tag == NOT_REPRODUCED and result.interpretations == ()


def test_a_minimum_beaten_is_contradicted_and_one_matched_holds():
    beaten = judge(
        fake_claim("optimum", 12.13, 0.017, ours_reading=11.5),
        Evaluation(PaperReading(), extras={"best": type("R", (), {"x": {"ks": 1.0}})()}),
        Evaluation(PaperReading.printed_text(), extras={"best": None}),
    )
    assert beaten.tag == CONTRADICTED and "better feasible design" in beaten.note
    matched = judged(fake_claim("optimum", 12.13, 0.017, ours_reading=12.12, ours_literal=150.0))
    assert matched.tag == UNDER_INTERPRETATION


def test_a_percentage_with_the_wrong_sign_is_not_reproduced():
    result = judged(fake_claim("value", 57.4, 0.05, ours_reading=-57.4))
    assert result.tag == NOT_REPRODUCED and "off by" in result.note
    # two percentages differ by percentage points (the reviewer read "+6.53 %" as relative)
    percent = judged(dataclasses.replace(fake_claim("value", 40.8, 0.05, ours_reading=47.33),
                                         unit="%"))
    assert percent.note == "off by +6.53 percentage points (tolerance ±0.05 percentage points)"


def test_table1_minimum_with_the_speed_in_km_per_s_is_not_reproduced():
    """At 3080 m/s the bump passes in 0.26 ms: the wheel cannot follow, so |DTL| reaches
    about k_t * 2a >= 1.5e6 N/m * 0.1 m = 150 kN for every admissible k_t. The solve_ivp
    reference below confirms it for the softest tyre the bounds allow (k_t = 1.5e6 N/m);
    12.13 kN is unattainable and the claim must not hold."""
    softest = {"kt": 1.5e6, "ks": 1e5, "cs": 1e4}
    reference = independent_max_dtl(softest, a=0.05, speed=3080.0) / 1e3
    assert reference > 100.0
    claim = next(c for c in CLAIMS if c.key == "table1_is_minimum")
    km_per_s = PaperReading(speed_unit="km/s")
    reading = Evaluation(km_per_s, seeds=1, optimiser_iterations=60, optimiser_particles=20)
    literal = Evaluation(PaperReading.printed_text(), seeds=1, optimiser_iterations=60,
                         optimiser_particles=20)
    result = judge(claim, reading, literal)
    assert result.ours > claim.printed + claim.tolerance
    assert not result.holds and not result.holds_printed_text
    assert result.tag == NOT_REPRODUCED
