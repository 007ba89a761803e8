"""A small campaign end to end, in minutes: calibrate thresholds, then evaluate against the
paper's scheme and the PX4 / ArduPilot checks on flights not used for calibration.

    .venv/bin/python examples/small_campaign.py [OUT] [--synthetic]

Re-running the same command resumes (finished flights are skipped).  The same as:

    airspeed-fdi calibrate --out OUT/cal --campaign models/campaigns/small.toml
    airspeed-fdi evaluate  --out OUT/eval --campaign models/campaigns/small.toml \
        --config OUT/cal/thresholds.toml
"""

from __future__ import annotations

import sys
from pathlib import Path

from airspeed_fdi.cli import main

ROOT = Path(__file__).resolve().parents[1]


def run(out: Path, synthetic: bool) -> int:
    campaign = ROOT / "models" / "campaigns" / "small.toml"
    extra = ["--backend", "synthetic", "--faults", ""] if synthetic else []
    cal = ["calibrate", "--out", str(out / "cal"), "--campaign", str(campaign)]
    rc = main(cal + (extra[:2]))
    if rc:
        return rc
    return main(["evaluate", "--out", str(out / "eval"), "--campaign", str(campaign),
                 "--config", str(out / "cal" / "thresholds.toml"), *extra])


if __name__ == "__main__":
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    sys.exit(run(Path(args[0]) if args else Path("campaign_out"), "--synthetic" in sys.argv))
