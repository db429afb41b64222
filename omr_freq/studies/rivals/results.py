"""Everything the rivals' chapter and notebook show, computed once and returned as one result."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

from omr_freq.analysis.frequency import FrequencyComparison, compare
from omr_freq.ledger import Claim
from omr_freq.params import ALL_OBSERVERS
from omr_freq.sim.result import SimulationResult
from omr_freq.studies.ren2020.design import PAPER_DESIGN, RobotDesign
from omr_freq.studies.ren2020.scenarios import run
from omr_freq.studies.rivals.claims import (
    cascade_noise,
    faleso_peaking_noise,
    geso_ramp_disturbance,
    seso_against_rivals,
    tvgeso_reduces_peaking,
)
from omr_freq.studies.rivals.comparison import (
    EqualNoisePoint,
    TradeOff,
    noise_std,
    observer_for,
    scorecard,
    tradeoff,
)
from omr_freq.threads import one_blas_thread

__all__ = ["LINEAR", "RivalsResults", "rivals"]

#: The observers with a transfer function (the frequency-domain comparison).
LINEAR: tuple[str, ...] = ("teso", "reso", "seso", "geso", "cascade")


@dataclass(frozen=True)
class RivalsResults:
    """The comparison of every observer.

    Attributes
    ----------
    frequency
        F -> F^ of the linear observers at the design's wo (5 rad/s: the paper's).
    peaking
        Fig. 7's loop (0.2 m and 0.2 m/s initial errors, 10 N step) per observer at that wo.
    trade
        Noise, peak and lag of every observer over the wo sweep.
    target_n
        The equal noise in N: TESO's F^ std at wo = 5 rad/s with the realistic sensors.
    equal
        Per observer, its measures and tracking at that noise (None if out of the sweep).
    scorecards
        Per observer, the paper's own tests at wo = 5 rad/s (:func:`scorecard`).
    claims
        The rival claims, in ledger order.
    """

    frequency: FrequencyComparison
    peaking: Mapping[str, SimulationResult]
    trade: TradeOff
    target_n: float
    equal: Mapping[str, EqualNoisePoint | None]
    scorecards: Mapping[str, Mapping[str, float]]
    claims: tuple[Claim, ...]


@one_blas_thread
def rivals(
    progress: Callable[[str], None] | None = None, design: RobotDesign = PAPER_DESIGN
) -> RivalsResults:
    """Run the whole comparison (about half a minute on one core) on the design's robot, with
    its LPD gains, at its wo (default the paper's)."""
    say = progress or (lambda _msg: None)
    wo = design.wo
    say("rivals: frequency domain of the linear observers")
    freq = compare(wo, params=design.robot, observers=LINEAR)
    sc = design.scenario("peaking-velocity")
    peaking = {n: run(sc, observer_for(sc.name, n, wo, design=design), "lpd")
               for n in ALL_OBSERVERS}  # fmt: skip
    say("rivals: the trade-off sweep (every observer over wo)")
    trade = tradeoff(ALL_OBSERVERS, progress=lambda n: say(f"  sweeping {n}"), design=design)
    say("rivals: equal noise and tracking")
    target = noise_std("teso", wo, design=design)
    equal = trade.equal_noise(target)
    say("rivals: the paper's tests for every observer")
    cards = {n: scorecard(n, wo, design=design) for n in ALL_OBSERVERS}
    say("rivals: claims")
    claims = (
        tvgeso_reduces_peaking(design), faleso_peaking_noise(design),
        geso_ramp_disturbance(design), cascade_noise(design), seso_against_rivals(equal, design),
    )  # fmt: skip
    return RivalsResults(freq, peaking, trade, target, equal, cards, claims)
