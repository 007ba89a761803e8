"""Checks shared by the detectors: one finite sample, one validated parameter table."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from airspeed_fdi.params import check_value


def finite_sample(x: Any, who: str) -> float:
    """``x`` as a float; ValueError naming the detector when it is not a finite number."""
    try:
        value = float(x)
    except (TypeError, ValueError):
        raise ValueError(f"{who}: sample must be a finite number, got {x!r}") from None
    if not math.isfinite(value):
        raise ValueError(f"{who}: sample must be a finite number, got {x!r}")
    return value


def validate(params: Any) -> None:
    """Check every field of a frozen parameter dataclass against its metadata (in place)."""
    cls_name = type(params).__name__
    for f in dataclasses.fields(params):
        value = getattr(params, f.name)
        if f.metadata.get("unit") is None:
            continue
        if isinstance(value, tuple):
            for v in value:
                if isinstance(v, bool) or not isinstance(v, (int, float)) \
                        or not math.isfinite(v):
                    raise ValueError(f"{cls_name}.{f.name}: entries must be finite "
                                     f"numbers, got {value!r}")
            continue
        object.__setattr__(params, f.name, check_value(cls_name, f, value, ""))
