"""Hop recovery: after a flip (or a roll) lands, hop takes over at the speed R(s) of the
landing state s (paper, section 3: R : s → αv, the hop speed most likely to recover).

This first R is a rule, not yet fitted from the log: the hop speed nearest the landing's own
forward COM speed, within the hop model's verified range, so the first recovery hop neither
brakes nor pushes much. The landing states stay in the log (``landings``), so a fitted R can
replace it by a query.
"""

from __future__ import annotations

from acrocur.physics import FigureState
from acrocur.skill_model import ChainModel

RECOVERY_HOPS = 5  # hops after the skill's landing (spec §5)


def recovery_speed(hop: ChainModel, landing: FigureState) -> float:
    """m/s: R(s), the hop speed to recover from landing state ``landing``."""
    lo, hi = hop.verified
    return min(hi, max(lo, landing.com_vx))
