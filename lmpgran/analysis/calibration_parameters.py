"""The contact parameters ``lmpgran calibrate`` can search: what each sets on a StatePoint, its scale and bounds."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from lmpgran.errors import ParameterError
from lmpgran.model import contact
from lmpgran.model.params import StatePoint

#: Γ of the impact speed at which ``restitution`` is judged (2Γg/ω, as the stiffness sweep at fixed restitution).
RESTITUTION_GAMMA = 2.5


@dataclass(frozen=True)
class Parameter:
    """A contact parameter calibrate can search.

    Attributes
    ----------
    name : str
        As the user names it (``--parameter``).
    fields : tuple of str
        The StatePoint fields it sets (the bed options may not give them).
    unit : str
    log_scale : bool
        Searched in ln p (positive quantities spanning decades) rather than in p.
    physical : tuple of float
        Open interval of physical values.
    default_bounds : tuple of float
    alternatives : str
        Which parameters would have to move when no value of this one meets the target.
    flank : float
        Half-width in u of the local lines (:func:`lmpgran.analysis.calibration.local_fit`): the search adds an
        evaluation this far on either side of its best one.
    tolerance : float
        The search's tolerance in u (bounded Brent's ``xatol``).
    """

    name: str
    fields: tuple
    unit: str
    log_scale: bool
    physical: tuple
    default_bounds: tuple
    alternatives: str
    flank: float
    tolerance: float

    def to_search(self, value: float) -> float:
        """The searched coordinate u of a value p."""
        return math.log(value) if self.log_scale else value

    def from_search(self, u: float) -> float:
        """The value p of a searched coordinate u, to 4 significant digits (run ids stay readable and stable)."""
        value = math.exp(u) if self.log_scale else u
        return float(f"{value:.4g}")

    def check_bounds(self, bounds: Sequence[float]) -> tuple[float, float]:
        """The bounds as (low, high), refused by name when reversed or not physical."""
        lo, hi = (float(b) for b in bounds)
        if not (math.isfinite(lo) and math.isfinite(hi)) or lo >= hi:
            raise ParameterError("bounds", f"{lo:g} {hi:g}", "give LO HI with LO < HI")
        low, high = self.physical
        if not (low < lo and hi < high):
            raise ParameterError("bounds", f"{lo:g} {hi:g}", f"{self.name} must lie in ({low:g}, {high:g}) {self.unit}")
        return lo, hi

    def set(self, base: Mapping, value: float) -> dict:
        """The StatePoint fields this parameter sets to ``value`` on the bed ``base``."""
        if self.name != "restitution":
            return {self.fields[0]: value}
        sp = StatePoint.from_dict(dict(base))
        speed = contact.reference_impact_speed(RESTITUTION_GAMMA, sp.frequency, sp.gravity, sp.diameter)
        return {"damping": float(f"{contact.damping_for_restitution(sp.contact, sp.mass / 2, speed, value):.5g}")}


PARAMETERS = {p.name: p for p in (
    Parameter("damping", ("damping",), "1/s", True, (0.0, math.inf), (250.0, 5000.0), "stiffness or friction",
              0.2, 0.05),
    Parameter("stiffness", ("stiffness",), "dyn/cm^1.5 (hertz) or dyn/cm (hooke)", True, (0.0, math.inf),
              (3e5, 3e7), "damping or friction", 0.3, 0.05),
    Parameter("restitution", ("damping",), "(particle pair, head-on at 2Γg/ω, Γ = 2.5)", False, (0.0, 1.0),
              (0.3, 0.95), "stiffness or friction", 0.03, 0.01),
)}


def parameter(name: str) -> Parameter:
    """The :class:`Parameter` called ``name``; ParameterError naming the known ones otherwise."""
    if name not in PARAMETERS:
        raise ParameterError("parameter", name, f"unknown; known: {', '.join(PARAMETERS)}")
    return PARAMETERS[name]
