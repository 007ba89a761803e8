"""Flight envelope: when the simulated flight counts as lost (loss of control)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from airspeed_fdi.params import param


@dataclass(frozen=True)
class EnvelopeParams:
    """Limits beyond which control is lost (``models/<aircraft>.toml [envelope]``)."""

    v_max: float = param(unit="m/s", description="overspeed: structural/flutter limit",
                         lo=0.0, strict_lo=True)
    v_min: float = param(unit="m/s", description="airspeed below which control is lost",
                         lo=0.0)
    bank_max: float = param(unit="rad", description="bank beyond which the aircraft departs",
                            lo=0.0, hi=3.2, strict_lo=True)
    gamma_max: float = param(unit="rad", description="|flight-path angle| limit (dive/zoom)",
                             lo=0.0, hi=1.6, strict_lo=True)
    h_min: float = param(unit="m", description="ground (terrain) altitude")
    roll_rate_rms_max: float = param(unit="rad/s", description="rms roll rate over "
                                     "roll_rms_window_s beyond which the roll loop is in a "
                                     "divergent limit cycle", lo=0.0, strict_lo=True)
    roll_rms_window_s: float = param(unit="s", description="averaging time of the roll-rate "
                                     "rms", lo=0.0, strict_lo=True)


def loss_of_control(v_air: float, alpha: float, alpha_stall: float, phi: float,
                    gamma: float, h: float, roll_rate_rms: float,
                    env: EnvelopeParams) -> str | None:
    """The reason control is lost at this state, or None while inside the envelope.

    ``roll_rate_rms``: running rms of the roll rate [rad/s] (see :class:`RollMonitor`).
    """
    if not all(math.isfinite(x) for x in (v_air, alpha, phi, gamma, h)):
        return "non-finite state"
    if h <= env.h_min:
        return "ground impact"
    if alpha >= alpha_stall or v_air <= env.v_min:
        return "stall"
    if v_air >= env.v_max:
        return "overspeed"
    if abs(phi) >= env.bank_max:
        return "roll departure"
    if abs(gamma) >= env.gamma_max:
        return "pitch departure"
    if roll_rate_rms >= env.roll_rate_rms_max:
        return "roll limit cycle"
    return None


class RollMonitor:
    """Running rms of the roll rate: ms += (p^2 - ms) (1 - exp(-dt / window))."""

    def __init__(self, window_s: float, dt: float) -> None:
        self.alpha = 1.0 - math.exp(-dt / window_s)
        self.mean_square = 0.0

    def update(self, p: float) -> float:
        self.mean_square += (p * p - self.mean_square) * self.alpha
        return math.sqrt(self.mean_square)
