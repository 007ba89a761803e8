"""Simulate one scenario and draw it: track, airspeeds (true, pitot, GPS+wind), throttle,
rpm and wind, written to examples/output/<scenario>.png.

    python examples/plot_flight.py [models/scenarios/pitot_clog.toml]
"""

from __future__ import annotations

import sys
from pathlib import Path

from airspeed_fdi.plant import SCENARIOS_DIR, load_scenario, simulate_flight
from airspeed_fdi.plant.plot import plot_flight


def main(argv: list[str]) -> int:
    path = Path(argv[0]) if argv else SCENARIOS_DIR / "pitot_clog.toml"
    flight = simulate_flight(load_scenario(path))
    out = Path(__file__).resolve().parent / "output" / f"{flight.scenario.name}.png"
    print(plot_flight(flight, out))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
