"""The source paper's claims as data, re-computed by our model, each with an evidence tag.

Every claim names its section, the quantity, the paper's printed value and unit, how we
compute it, and which of the paper's ambiguities (the *interpretations*) it depends on. A
report evaluates each claim twice: under the chosen reading and under the printed text, and
tags it:

- ``reproduced``: our value agrees with the printed one within its printed precision under
  the printed text itself;
- ``reproduced under an interpretation``: it agrees only under the chosen reading (the
  interpretations it needs are named);
- ``not reproduced``: it agrees under neither (our value is shown);
- ``contradicted``: the claim is refuted, e.g. a better feasible design than the paper's
  optimum exists (and is shown), or the paper's design breaks the paper's own constraint.

Nothing here is typed in from our results: every "ours" value is computed when the report runs.

Comparison rules, one per claim kind (:func:`claim_holds`; ``t`` is the claim's tolerance,
in the claim's unit; a NaN "ours" never holds):

- ``"value"``, a printed number, e.g. a percentage reduction such as "BA reduced by 57.4 %":
  holds iff ``|ours - printed| <= t``. For a percentage ``t`` is in percentage points
  (absolute, not relative), and the sign is part of the value: an *increase* of 57.4 % is
  114.8 points away from a 57.4 % reduction, not a match.
- ``"at_most"`` / ``"at_least"``, a bound the paper asserts ("meets f <= 10.2 Hz", "the SWS
  is higher"): holds iff ``ours <= printed + t`` / ``ours >= printed - t``. One-sided: any
  margin on the asserted side holds.
- ``"optimum"``, "the printed value is the minimum" (``ours`` = the best feasible value our
  optimiser finds, an upper bound on the true minimum): holds iff
  ``|ours - printed| <= t``. Two conditions, both needed:
  *nothing better* (``ours >= printed - t``; a feasible design more than ``t`` below the
  printed value refutes the claim: tagged ``contradicted``, the design shown), and
  *attainable* (``ours <= printed + t``: a feasible design of ours reaches the printed
  value, so the printed optimum exists under this reading). Our value far above the printed
  one is *not* support: the paper's minimum may be unreachable under the reading (e.g. the
  speed read as km/s gives 150 kN against the printed 12.13 kN), or our search was weaker;
  either way the claim is ``not reproduced``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np
import param

from .optimise.problem import SuspensionProblem
from .optimise.pso import ParticleSwarm
from .road import Bump, RandomRoad
from .vehicle import QuarterCar

REPRODUCED = "reproduced"
UNDER_INTERPRETATION = "reproduced under an interpretation"
NOT_REPRODUCED = "not reproduced"
CONTRADICTED = "contradicted"
TAGS = (REPRODUCED, UNDER_INTERPRETATION, NOT_REPRODUCED, CONTRADICTED)

PRINTED_BUMP_SPEED = 3.08
"""The bump speed as printed: "V = 3.08 km/s" (its unit is the ambiguity)."""
SPEED_UNITS = {"km/h": 1000.0 / 3600.0, "km/s": 1000.0}
"""Metres per second in one of each unit the printed speed may be read in."""

class PaperReading(param.Parameterized):
    """How to read the paper where its text is ambiguous or mistyped (see NOTES.md).

    The default is the reading that reproduces the paper's results; ``printed_text()``
    gives the literal one.
    """

    speed_unit = param.Selector(
        objects=list(SPEED_UNITS),
        default="km/h",
        doc="Unit of the printed bump speed 'V = 3.08 km/s': 'km/h' (0.856 m/s) or as printed.",
    )
    bounds = param.Selector(
        objects=["swapped", "printed"],
        default="swapped",
        doc="Bounds of Eq. (4): the k_t and k_s labels swapped, or as printed.",
    )
    table1_half_height = param.Number(
        default=0.05,
        bounds=(0.0, None),
        inclusive_bounds=(False, True),
        doc="Bump half height a (m) used for Table 1: 0.05 m reproduces it, 0.035 m is printed.",
    )

    @classmethod
    def printed_text(cls) -> PaperReading:
        """The paper read literally: speed in km/s, bounds as printed, a = 0.035 m."""
        return cls(speed_unit="km/s", bounds="printed", table1_half_height=0.035)

    def differences(self) -> tuple[str, ...]:
        """Names of the interpretations in which this reading departs from the printed text."""
        literal = self.printed_text()
        return tuple(
            name for name in ("speed_unit", "bounds", "table1_half_height")
            if getattr(self, name) != getattr(literal, name)
        )

    def describe(self) -> dict[str, str]:
        """The reading, one readable line per interpretation."""
        return {
            "speed_unit": f"bump speed 3.08 {self.speed_unit} = "
            f"{PRINTED_BUMP_SPEED * SPEED_UNITS[self.speed_unit]:.4g} m/s",
            "bounds": f"bounds {self.bounds}",
            "table1_half_height": f"Table 1 bump half height a = {self.table1_half_height} m",
        }

    def bump(self, half_height: float = 0.035) -> Bump:
        """The bump of Eq. (2) under this reading (m, m/s)."""
        speed = PRINTED_BUMP_SPEED * SPEED_UNITS[self.speed_unit]
        return Bump(half_height=half_height, speed=speed)

    def problem(self, half_height: float = 0.035) -> SuspensionProblem:
        """The optimisation problem of Eq. (4) under this reading."""
        problem = SuspensionProblem.preset(self.bounds)
        problem.bump = self.bump(half_height)
        return problem


@dataclass(frozen=True)
class Claim:
    """One checkable statement of the paper.

    ``compute(context)`` returns our value in ``unit``. ``kind`` says how it is judged
    (the module's comparison rules, :func:`claim_holds`): ``"value"`` (|ours - printed| <=
    tolerance), ``"at_most"`` / ``"at_least"`` (a bound the paper asserts), or ``"optimum"``
    (ours is the best feasible value our optimiser finds; holds only within the tolerance
    of the printed optimum on both sides; contradicted when it beats it by more).
    """

    key: str
    section: str
    statement: str
    quantity: str
    printed: float
    unit: str
    tolerance: float
    compute: Callable[[Evaluation], float]
    depends_on: tuple[str, ...] = ()
    kind: str = "value"
    tolerance_reason: str = "half a unit of the printed precision"
    violation_is_contradiction: bool = False

    @property
    def relation(self) -> str:
        """How ``printed`` reads in a table: ``"≤ "`` or ``"≥ "`` for a bound the paper
        asserts, ``""`` for a printed value or optimum."""
        return {"at_most": "≤ ", "at_least": "≥ "}.get(self.kind, "")


@dataclass(frozen=True)
class ClaimResult:
    """A claim judged under one reading and under the printed text."""

    claim: Claim
    ours: float
    holds: bool
    ours_printed_text: float
    holds_printed_text: bool
    tag: str
    interpretations: tuple[str, ...]
    note: str = ""
    design: dict | None = None
    """The better feasible design (SI) that contradicts an ``optimum`` claim, if any."""

    @property
    def difference(self) -> float:
        """Ours minus printed (in the claim's unit)."""
        return self.ours - self.claim.printed

    def to_row(self) -> dict:
        """A flat, display-ready record."""
        claim = self.claim
        return {
            "claim": claim.key,
            "section": claim.section,
            "quantity": claim.quantity,
            "unit": claim.unit,
            "printed": claim.printed,
            "ours": self.ours,
            "difference": self.difference,
            "tag": self.tag,
            "interpretation": ", ".join(self.interpretations),
            "ours (printed text)": self.ours_printed_text,
            "holds (printed text)": self.holds_printed_text,
            "note": self.note,
        }


class CheckStopped(Exception):
    """The paper check was stopped (its ``should_stop()`` answered True) before its end."""


@dataclass
class Evaluation:
    """Model results under one reading, computed once and shared by the claims.

    ``should_stop()``, if given, is asked after every swarm iteration: True ends the check
    with :class:`CheckStopped` (within one iteration of 70 designs, about a millisecond).
    """

    reading: PaperReading
    seeds: int = 3
    optimiser_iterations: int = 2000
    optimiser_particles: int = 70
    extras: dict = field(default_factory=dict)
    should_stop: Callable[[], bool] | None = None

    def check_stop(self) -> None:
        """Raise :class:`CheckStopped` if the check was asked to stop."""
        if self.should_stop is not None and self.should_stop():
            raise CheckStopped("the paper check was stopped")

    @cached_property
    def ga(self) -> QuarterCar:
        return QuarterCar.preset("sun2007_ga")

    @cached_property
    def pso(self) -> QuarterCar:
        return QuarterCar.preset("paper_pso")

    def _bump_metrics(self, car: QuarterCar):
        bump = self.reading.bump()
        return car.bump_response(bump, t_end=bump.end + 4.5, dt=1e-3).metrics()

    @cached_property
    def ga_bump(self):
        return self._bump_metrics(self.ga)

    @cached_property
    def pso_bump(self):
        return self._bump_metrics(self.pso)

    @cached_property
    def ga_random(self):
        return self.ga.road_response(RandomRoad())

    @cached_property
    def pso_random(self):
        return self.pso.road_response(RandomRoad())

    def best_design(self):
        """Our best feasible optimum of Eq. (4) (bump a = 0.035 m) over ``seeds`` swarms.

        The system is linear, so max |DTL| scales with the bump height and the same design
        is optimal for every height: one search serves Table 1's height too.
        """
        if "best" not in self.extras:
            problem = self.reading.problem()
            results = []
            for seed in range(self.seeds):
                run = ParticleSwarm(
                    n_particles=self.optimiser_particles,
                    n_iterations=self.optimiser_iterations,
                    seed=seed,
                ).run(problem)
                while run.advance():
                    self.check_stop()
                results.append(run.result())
            feasible = [r for r in results if r.feasible]
            self.extras["best"] = min(feasible, key=lambda r: r.fun) if feasible else None
        return self.extras["best"]

    def design_value(self, design: dict, half_height: float = 0.035) -> float:
        """max |DTL| (kN) of a design ``{"kt", "ks", "cs"}`` over this reading's bump."""
        from .objective import max_abs_dtl

        row = np.array([[design["kt"], design["ks"], design["cs"]]])
        return float(max_abs_dtl(row, self.reading.bump(half_height))[0]) / 1e3

    def paper_design_feasible(self) -> bool:
        """Whether Table 2's PSO design is feasible for Eq. (4) under this reading."""
        problem = self.reading.problem()
        return bool(problem.is_feasible(np.array([[self.pso.kt, self.pso.ks, self.pso.cs]]))[0])


def _reduction(before: float, after: float) -> float:
    """Percentage reduction from ``before`` to ``after``."""
    return 100.0 * (before - after) / before


def _within_bounds_violation(ev: Evaluation) -> float:
    """How far (relative, 0 = inside) the paper's PSO design lies outside Eq. (4)'s box."""
    problem = ev.reading.problem()
    x = np.array([ev.pso.kt, ev.pso.ks, ev.pso.cs])
    lower, upper = np.asarray(problem.lower), np.asarray(problem.upper)
    outside = np.maximum(lower - x, 0.0) + np.maximum(x - upper, 0.0)
    return float(np.max(outside / (upper - lower)))


def _unsprung_frequency(car: QuarterCar) -> float:
    return car.unsprung_natural_frequency


def _best_feasible_value(ev: Evaluation) -> float:
    best = ev.best_design()
    return math.nan if best is None else ev.design_value(best.x)


def _best_feasible_table1(ev: Evaluation) -> float:
    best = ev.best_design()
    return math.nan if best is None else ev.design_value(best.x, ev.reading.table1_half_height)


CLAIMS: tuple[Claim, ...] = (
    Claim(
        key="damage_fourth_power",
        section="1",
        statement="a 10% increase in the dynamic tyre load will cause an approximately 50% "
        "increase in pavement damage",
        quantity="pavement damage increase for +10 % load (fourth-power law)",
        printed=50.0,
        unit="%",
        tolerance=5.0,
        tolerance_reason="the paper says 'approximately'; 1.1^4 - 1 is the whole computation",
        compute=lambda ev: 100.0 * (1.1**4 - 1.0),
    ),
    Claim(
        key="pso_within_bounds",
        section="3, Table 2",
        statement="the PSO optimum (Table 2) solves Eq. (4) within its bounds",
        quantity="PSO design's distance outside the bounds (fraction of range)",
        printed=0.0,
        unit="-",
        tolerance=0.0,
        kind="at_most",
        compute=_within_bounds_violation,
        depends_on=("bounds",),
        violation_is_contradiction=True,
    ),
    Claim(
        key="pso_frequency_constraint",
        section="3, Table 2",
        statement="the PSO optimum meets 9.8 <= unsprung natural frequency <= 10.2",
        quantity="PSO design's unsprung natural frequency (at most 10.2 Hz)",
        printed=10.2,
        unit="Hz",
        tolerance=0.0,
        kind="at_most",
        compute=lambda ev: _unsprung_frequency(ev.pso),
        violation_is_contradiction=True,
    ),
    Claim(
        key="ga_same_problem",
        section="4",
        statement="the GA parameters are for the same passive suspension system",
        quantity="GA design's unsprung natural frequency (at most 10.2 Hz)",
        printed=10.2,
        unit="Hz",
        tolerance=0.0,
        kind="at_most",
        compute=lambda ev: _unsprung_frequency(ev.ga),
        violation_is_contradiction=True,
    ),
    Claim(
        key="bump_ptp_ba_reduction",
        section="4.1",
        statement="peak-to-peak BA reduced by 57.4% (PSO vs GA, bump)",
        quantity="reduction of peak-to-peak body acceleration",
        printed=57.4,
        unit="%",
        tolerance=0.05,
        compute=lambda ev: _reduction(ev.ga_bump.ptp_body_acc, ev.pso_bump.ptp_body_acc),
        depends_on=("speed_unit",),
    ),
    Claim(
        key="bump_ptp_dtl_reduction",
        section="4.1",
        statement="peak-to-peak DTL reduced by 58.3% (PSO vs GA, bump)",
        quantity="reduction of peak-to-peak dynamic tyre load",
        printed=58.3,
        unit="%",
        tolerance=0.05,
        compute=lambda ev: _reduction(ev.ga_bump.ptp_dtl, ev.pso_bump.ptp_dtl),
        depends_on=("speed_unit",),
    ),
    Claim(
        key="bump_ptp_sws_higher",
        section="4.1",
        statement="the PTP value of the SWS using PSO is higher than that using GA",
        quantity="change of peak-to-peak SWS, PSO vs GA (positive = higher)",
        printed=0.0,
        unit="%",
        tolerance=0.0,
        kind="at_least",
        compute=lambda ev: -_reduction(ev.ga_bump.ptp_sws, ev.pso_bump.ptp_sws),
        depends_on=("speed_unit",),
    ),
    Claim(
        key="bump_cycles_halved",
        section="4.1",
        statement="the number of vibrating cycles is reduced by half",
        quantity="SWS cycles after the bump, PSO / GA",
        printed=0.5,
        unit="-",
        tolerance=0.1,
        tolerance_reason="'by half' is approximate and cycles are counted in half cycles",
        compute=lambda ev: ev.pso_bump.cycles / ev.ga_bump.cycles,
        depends_on=("speed_unit",),
    ),
    Claim(
        key="bump_settling_shorter",
        section="4.1",
        statement="the suspension obtained using PSO can cut down the settling time",
        quantity="settling time after the bump, PSO minus GA (negative = shorter)",
        printed=0.0,
        unit="s",
        tolerance=0.0,
        kind="at_most",
        compute=lambda ev: ev.pso_bump.settling_time - ev.ga_bump.settling_time,
        depends_on=("speed_unit",),
    ),
    Claim(
        key="random_rms_ba_reduction",
        section="4.2",
        statement="the RMS values of BA are reduced by 40.8% compared with GA",
        quantity="reduction of RMS body acceleration (random road, 0.25-20 Hz)",
        printed=40.8,
        unit="%",
        tolerance=0.05,
        compute=lambda ev: _reduction(ev.ga_random.rms["ba"], ev.pso_random.rms["ba"]),
    ),
    Claim(
        key="random_rms_dtl_reduction",
        section="4.2",
        statement="the RMS values of DTL are reduced by 26.1% compared with GA",
        quantity="reduction of RMS dynamic tyre load (random road, 0.25-20 Hz)",
        printed=26.1,
        unit="%",
        tolerance=0.05,
        compute=lambda ev: _reduction(ev.ga_random.rms["dtl"], ev.pso_random.rms["dtl"]),
    ),
    Claim(
        key="table1_converged_value",
        section="3, Table 1",
        statement="the optimum is stable at 12.13 kN for Ni = 2000 with Np >= 70",
        quantity="max |DTL| of the Table 2 PSO design over the Table 1 bump",
        printed=12.13,
        unit="kN",
        tolerance=0.005 + 0.001 * 12.13,
        tolerance_reason="half a unit of the printed 0.01 kN plus 0.1 % for the unknown "
        "accuracy of the paper's own time integration",
        compute=lambda ev: ev.design_value(ev.pso.design, ev.reading.table1_half_height),
        depends_on=("speed_unit", "table1_half_height"),
    ),
    Claim(
        key="table1_is_minimum",
        section="3, Table 1",
        statement="12.13 kN is the minimum of max |DTL| (Table 1, Ni = 2000, Np >= 70)",
        quantity="best feasible max |DTL| our swarm finds over the Table 1 bump",
        printed=12.13,
        unit="kN",
        tolerance=0.005 + 0.001 * 12.13,
        kind="optimum",
        compute=_best_feasible_table1,
        depends_on=("speed_unit", "bounds", "table1_half_height"),
    ),
    Claim(
        key="table2_is_optimum",
        section="4, Table 2",
        statement="the PSO parameters of Table 2 are the optimum of Eq. (4)",
        quantity="best feasible max |DTL| our swarm finds (bump a = 0.035 m) vs Table 2's",
        printed=math.nan,
        unit="kN",
        tolerance=0.005,
        kind="optimum",
        compute=_best_feasible_value,
        depends_on=("speed_unit", "bounds"),
        violation_is_contradiction=True,
    ),
)


def _value_rule(ours: float, printed: float, tolerance: float) -> bool:
    return abs(ours - printed) <= tolerance


def _at_most_rule(ours: float, printed: float, tolerance: float) -> bool:
    return ours <= printed + tolerance


def _at_least_rule(ours: float, printed: float, tolerance: float) -> bool:
    return ours >= printed - tolerance


def _optimum_rule(ours: float, printed: float, tolerance: float) -> bool:
    nothing_better = ours >= printed - tolerance
    attainable = ours <= printed + tolerance
    return nothing_better and attainable


COMPARISON_RULES: dict[str, Callable[[float, float, float], bool]] = {
    "value": _value_rule,
    "at_most": _at_most_rule,
    "at_least": _at_least_rule,
    "optimum": _optimum_rule,
}
"""Claim kind -> ``rule(ours, printed, tolerance)``: see the module's comparison rules."""


def claim_holds(claim: Claim, ours: float, printed: float) -> bool:
    """Whether ``claim`` holds with our value ``ours`` against ``printed`` (its kind's rule;
    a non-finite value on either side never holds)."""
    try:
        rule = COMPARISON_RULES[claim.kind]
    except KeyError:
        raise ValueError(f"unknown claim kind {claim.kind!r}") from None
    if not (math.isfinite(ours) and math.isfinite(printed)):
        return False
    return rule(ours, printed, claim.tolerance)


def _printed_value(claim: Claim, ev: Evaluation) -> float:
    """The printed value; for ``table2_is_optimum``, Table 2's design evaluated by us.

    That design has to be feasible under the reading to be an optimum at all: if it is
    not, the value is NaN and the claim cannot hold.
    """
    if claim.key != "table2_is_optimum":
        return claim.printed
    return ev.design_value(ev.pso.design) if ev.paper_design_feasible() else math.nan


def judge(claim: Claim, reading: Evaluation, literal: Evaluation) -> ClaimResult:
    """Evaluate ``claim`` under a reading and under the printed text, and tag it."""
    printed = _printed_value(claim, reading)
    ours = claim.compute(reading)
    holds = claim_holds(claim, ours, printed)
    printed_literal = _printed_value(claim, literal)
    if set(claim.depends_on) & set(reading.reading.differences()):
        ours_literal = claim.compute(literal)
    else:
        ours_literal = ours
    holds_literal = claim_holds(claim, ours_literal, printed_literal)
    needed = tuple(
        reading.reading.describe()[name]
        for name in claim.depends_on
        if name in reading.reading.differences()
    )
    note, design = "", None
    if holds_literal:
        tag, needed = REPRODUCED, ()
    elif holds and needed:
        tag = UNDER_INTERPRETATION
    elif claim.kind == "optimum" and math.isfinite(ours) and ours < printed - claim.tolerance:
        tag = CONTRADICTED
        design = dict(reading.best_design().x)
        note = "better feasible design: " + ", ".join(f"{k} = {v:,.0f}" for k, v in design.items())
    elif claim.violation_is_contradiction and not holds:
        tag = CONTRADICTED
    else:
        tag, needed = NOT_REPRODUCED, ()
        if claim.kind == "value" and math.isfinite(ours):
            # a difference of two percentages is in percentage points, not per cent
            unit = {"-": "", "%": " percentage points"}.get(claim.unit, f" {claim.unit}")
            note = f"off by {ours - printed:+.3g}{unit} (tolerance ±{claim.tolerance:.3g}{unit})"
    claim = replace(claim, printed=printed)
    return ClaimResult(
        claim, ours, holds, ours_literal, holds_literal, tag, needed, note, design
    )


@dataclass(frozen=True)
class PaperReport:
    """Every claim judged, with the reading used."""

    reading: dict
    results: tuple[ClaimResult, ...]

    def rows(self) -> list[dict]:
        return [result.to_row() for result in self.results]

    def by_key(self, key: str) -> ClaimResult:
        for result in self.results:
            if result.claim.key == key:
                return result
        raise KeyError(key)

    def to_markdown(self) -> str:
        """The report as a Markdown table, with the reading stated above it."""
        lines = ["# Paper check", "", "Reading used:", ""]
        lines += [f"- {text}" for text in self.reading.values()]
        lines += [
            "",
            "| section | claim | printed | ours | unit | tag | interpretation | "
            "ours (printed text) | note |",
            "|---|---|---|---|---|---|---|---|---|",
        ]
        for r in self.results:
            c = r.claim
            cells = (
                c.section, c.statement, c.relation + _fmt(c.printed), _fmt(r.ours), c.unit,
                f"**{r.tag}**",
                ", ".join(r.interpretations), _fmt(r.ours_printed_text), r.note,
            )
            lines.append("| " + " | ".join(cell.replace("|", "\\|") for cell in cells) + " |")
        return "\n".join(lines) + "\n"


def _fmt(value: float) -> str:
    if not math.isfinite(value):
        return "n/a"
    return f"{value:.4g}" if abs(value) < 1e4 else f"{value:,.0f}"


def check_paper(
    reading: PaperReading | None = None,
    seeds: int = 3,
    claims: tuple[Claim, ...] = CLAIMS,
    progress: Callable[[int, int, str], None] | None = None,
    should_stop: Callable[[], bool] | None = None,
) -> PaperReport:
    """Re-compute every claim under ``reading`` (default: the reproducing reading).

    ``progress(done, total, key)`` is called after each claim. The optimisation claims run
    ``seeds`` particle swarms of the paper's size (70 x 2000) per reading (two readings:
    ``reading`` and the printed text; about 1 s per swarm). ``should_stop()`` is asked
    before each claim and after every swarm iteration; True raises :class:`CheckStopped`.
    """
    reading = reading or PaperReading()
    under_reading = Evaluation(reading, seeds=seeds, should_stop=should_stop)
    literal = Evaluation(PaperReading.printed_text(), seeds=seeds, should_stop=should_stop)
    results = []
    for done, claim in enumerate(claims, start=1):
        under_reading.check_stop()
        results.append(judge(claim, under_reading, literal))
        if progress is not None:
            progress(done, len(claims), claim.key)
    return PaperReport(reading=reading.describe(), results=tuple(results))
