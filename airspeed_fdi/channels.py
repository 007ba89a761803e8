"""Residual channels: residual generator -> optional whitening -> detectors -> decision d_i.

A :class:`ChannelConfig` says, for one residual, which generator gives it (a *residual kind*
of :data:`RESIDUAL_KINDS`), the AR whitening coefficients applied before its detectors (Fig. 8;
empty or zeros = none), its detectors (:class:`DetectorConfig`, each a *detector kind* of
:data:`DETECTOR_KINDS` with its threshold and options) and whether it needs a valid GPS fix.
The channel decides H1 (``d_i``) when any of its detectors reaches its threshold.

The diagnoser's channels are :attr:`airspeed_fdi.config.DiagnoserConfig.channels`, a list
built by :func:`legacy_channels` from the flat parameters that the FMU and older TOML files
use (``gamma1``, ``r1_ar1``, ``glrt_window``, ...): that function and
:func:`flat_from_tables` (the ``[diagnoser.channels.rN]`` TOML tables) are the one place that
maps between the two forms.

Adding a detector is one module (a class with ``name``, ``statistic``, ``update(x)``,
``reset()``, picklable; parameters a frozen dataclass of :func:`airspeed_fdi.params.param`
fields) and one :func:`register_detector` call; adding a residual kind is one
:func:`register_residual` call with the function that takes it from a
:class:`ResidualSample`.  Only the kinds marked ``compiled`` run in the compiled kernel; a
configuration with any other detector runs on the streaming (object) path.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, NamedTuple

from airspeed_fdi.params import check_value, param

NULL_SCALES = ("h1", "refit")
#: the built-in channels, in record order (outputs r1..r3, g1..g3, d1..d3)
BUILTIN_CHANNELS = ("r1", "r2", "r3")
PRIMARY_KIND = "cauchy_glrt"  #: the detector whose statistic is the record's g_i


class ResidualSample(NamedTuple):
    """What the residual generators give on one sample, from which each residual is taken."""

    ekf_innovation: float  #: R1 (17): pitot minus GPS+wind airspeed [m/s]
    observer_innovation: float  #: R2 (37): pitot minus thrust-observer airspeed [m/s]
    v_gps2air: float  #: airspeed from GPS and the estimated wind [m/s]
    v_thrust: float  #: airspeed the propeller thrust implies [m/s]


class ResidualKind(NamedTuple):
    value: Callable[[ResidualSample], float]
    needs_gps: bool
    description: str


class DetectorKind(NamedTuple):
    params: type  #: frozen dataclass of the kind's options (param() fields)
    build: Callable[[Any], Any]  #: params -> a fresh detector object
    compiled: bool  #: implemented by the compiled diagnoser kernel


RESIDUAL_KINDS: dict[str, ResidualKind] = {}
DETECTOR_KINDS: dict[str, DetectorKind] = {}


def register_residual(name: str, value: Callable[[ResidualSample], float], needs_gps: bool,
                      description: str) -> None:
    """Make a residual kind available to channel configurations under ``name``."""
    RESIDUAL_KINDS[name] = ResidualKind(value, needs_gps, description)


def register_detector(name: str, params: type, build: Callable[[Any], Any],
                      compiled: bool = False) -> None:
    """Make a detector kind available to channel configurations under ``name``."""
    DETECTOR_KINDS[name] = DetectorKind(params, build, compiled)


def residual_r3(v_gps2air: float, v_thrust: float) -> float:
    """(38) R3 = v_gps2air - v_thrust [m/s]: the two redundant airspeeds compared."""
    return v_gps2air - v_thrust


def _ekf_innovation(s: ResidualSample) -> float:
    return s.ekf_innovation


def _observer_innovation(s: ResidualSample) -> float:
    return s.observer_innovation


def _gps_thrust(s: ResidualSample) -> float:
    return residual_r3(s.v_gps2air, s.v_thrust)


# (module-level functions, not lambdas: a diagnoser holding them pickles)
register_residual("wind_ekf", _ekf_innovation, True, "R1 (17): innovation of the wind EKF")
register_residual("thrust_observer", _observer_innovation, False,
                  "R2 (37): innovation of the thrust observer")
register_residual("gps_thrust", _gps_thrust, True,
                  "R3 (38): GPS+wind airspeed minus thrust airspeed")
#: residual kind of each built-in channel
BUILTIN_RESIDUALS = dict(zip(BUILTIN_CHANNELS, ("wind_ekf", "thrust_observer", "gps_thrust"),
                             strict=True))


@dataclass(frozen=True)
class CauchyGLRTParams:
    """Options of the sliding-window Cauchy GLRT (39)-(42)."""

    window: int = param(25, "samples", "GLRT window length N", 3)
    null_scale: str = param("h1", "", "'h1' = paper's (42), 'refit' = textbook null scale",
                            choices=NULL_SCALES)

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            object.__setattr__(self, f.name, check_value("", f, getattr(self, f.name), ""))


def _cauchy(p: CauchyGLRTParams) -> Any:
    from airspeed_fdi.glrt import CauchyGLRT

    return CauchyGLRT(p.window, null_scale=p.null_scale)


register_detector(PRIMARY_KIND, CauchyGLRTParams, _cauchy, compiled=True)


def _register_v2() -> None:
    """The research detectors of :mod:`airspeed_fdi.detectors` (streaming path only)."""
    from airspeed_fdi.detectors import (
        MatchedGLRParams,
        RampGLR,
        StepGLR,
        VarianceDrop,
        VarianceDropParams,
    )

    register_detector(StepGLR.name, MatchedGLRParams, StepGLR)
    register_detector(RampGLR.name, MatchedGLRParams, RampGLR)
    register_detector(VarianceDrop.name, VarianceDropParams, VarianceDrop)


_register_v2()


@dataclass(frozen=True)
class DetectorConfig:
    """One detector of a channel: its kind, threshold (on its statistic) and options."""

    kind: str
    threshold: float
    options: tuple[tuple[str, Any], ...] = ()

    def __post_init__(self) -> None:
        if self.kind not in DETECTOR_KINDS:
            raise ValueError(f"kind: unknown detector kind {self.kind!r} "
                             f"(known: {', '.join(sorted(DETECTOR_KINDS))})")
        t = self.threshold
        if isinstance(t, bool) or not isinstance(t, (int, float)) or not t > 0.0:
            raise ValueError(f"threshold: must be a positive number, got {t!r}")
        object.__setattr__(self, "threshold", float(t))
        object.__setattr__(self, "options", tuple(sorted(dict(self.options).items())))
        self.params()  # validates every option (ValueError naming it)

    def params(self) -> Any:
        """The kind's parameter dataclass built from the options."""
        cls = DETECTOR_KINDS[self.kind].params
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(dict(self.options)) - names)
        if unknown:
            raise ValueError(f"{unknown[0]}: not an option of detector kind {self.kind!r} "
                             f"(options: {', '.join(sorted(names))})")
        opts = {k: (tuple(v) if isinstance(v, list) else v) for k, v in self.options}
        return cls(**opts)

    def build(self) -> Any:
        """A fresh detector object."""
        return DETECTOR_KINDS[self.kind].build(self.params())

    @property
    def compiled(self) -> bool:
        return DETECTOR_KINDS[self.kind].compiled


@dataclass(frozen=True)
class ChannelConfig:
    """One residual channel (module docstring); ``detectors[0]`` is the Cauchy GLRT whose
    statistic is the record's ``g_i``."""

    name: str
    residual: str
    whitening: tuple[float, ...]
    detectors: tuple[DetectorConfig, ...]
    needs_gps: bool

    def __post_init__(self) -> None:
        if self.residual not in RESIDUAL_KINDS:
            raise ValueError(f"{self.name}.residual: unknown residual kind {self.residual!r} "
                             f"(known: {', '.join(sorted(RESIDUAL_KINDS))})")
        if not self.detectors:
            raise ValueError(f"{self.name}.detectors: a channel needs at least one detector")

    @property
    def threshold(self) -> float:
        """The primary detector's threshold gamma_i."""
        return self.detectors[0].threshold

    @property
    def compiled(self) -> bool:
        """True when the compiled kernel implements every detector of the channel."""
        return all(d.compiled for d in self.detectors)


# ----------------------------------------------------------------------------- mapping
def legacy_channels(config: Any) -> tuple[ChannelConfig, ...]:
    """The channel list of a :class:`~airspeed_fdi.config.DiagnoserConfig` from its flat
    fields (``gamma<i>``, ``r<i>_ar1/2``, ``glrt_window``, ``null_scale``) and its
    ``extra_detectors``."""
    extras: dict[str, list[DetectorConfig]] = {n: [] for n in BUILTIN_CHANNELS}
    for channel, det in config.extra_detector_configs:
        extras[channel].append(det)
    out = []
    for i, name in enumerate(BUILTIN_CHANNELS, 1):
        primary = DetectorConfig(PRIMARY_KIND, getattr(config, f"gamma{i}"),
                                 (("window", config.glrt_window),
                                  ("null_scale", config.null_scale)))
        kind = BUILTIN_RESIDUALS[name]
        out.append(ChannelConfig(
            name, kind,
            (getattr(config, f"{name}_ar1"), getattr(config, f"{name}_ar2")),
            (primary, *extras[name]), RESIDUAL_KINDS[kind].needs_gps))
    return tuple(out)


_CHANNEL_KEYS = ("residual", "whitening", "threshold", "sigma", "detectors")
#: the v2 detectors of each channel table (airspeed_fdi.v2_channels.V2_DETECTORS; repeated
#: here because that module imports the detectors, which this registry must not need)
V2_TABLE_DETECTORS: dict[str, tuple[str, ...]] = {
    "r1": ("step_huber", "ramp_huber", "step_kf"),
    "r2": ("step_huber", "ramp_huber", "step_kf", "jump"),
    "r3": ("step_huber", "ramp_huber", "gps_jump"),
    "clog": ("variance_drop",),
}
_CLOG_KEYS = ("ratio", "detectors")


def _v2_detector_tables(name: str, detectors: Mapping, here: str) -> dict[str, Any]:
    """Flat ``threshold_<channel>_<detector>`` keys of ``[...channels.<name>.detectors.<d>]``
    tables (each ``threshold = <nats>``)."""
    flat: dict[str, Any] = {}
    known = V2_TABLE_DETECTORS[name]
    for det, entry in detectors.items():
        at = f"{here}.detectors.{det}"
        if det not in known:
            raise ValueError(f"{at}: unknown v2 detector {det!r} (channel {name}: "
                             f"{', '.join(known)})")
        if not isinstance(entry, Mapping) or set(entry) != {"threshold"}:
            raise ValueError(f"{at}: expected a table with only threshold = <nats>")
        flat[f"threshold_{name}_{det}"] = entry["threshold"]
    return flat


def flat_from_tables(tables: Any, source: str) -> tuple[dict[str, Any],
                                                        tuple[tuple[str, DetectorConfig], ...]]:
    """The flat keys and extra detectors of ``[diagnoser.channels.<name>]`` tables.

    Each table may give ``whitening = [a1, a2]``, ``threshold`` (the Cauchy GLRT's gamma_i)
    and ``detectors = [{kind = ..., threshold = ..., <options>}, ...]``; the first
    ``cauchy_glrt`` entry is the primary detector (its ``window`` and ``null_scale`` are the
    shared ``glrt_window`` / ``null_scale``), the others run beside it.  For the v2
    detection a table may give ``sigma`` (``r<i>_sigma``) and, as sub-tables
    ``[diagnoser.channels.r<i>.detectors.<detector>] threshold = <nats>``, the thresholds of
    its v2 detectors (flat ``threshold_r<i>_<detector>``); the table
    ``[diagnoser.channels.clog]`` gives ``ratio`` (``clog_ratio``) and
    ``[...clog.detectors.variance_drop] threshold``.  Raises ValueError naming the table and
    key for an unknown channel, key, detector kind or bad option.
    """
    where = f"{source}: diagnoser.channels"
    if not isinstance(tables, Mapping):
        raise ValueError(f"{where}: expected tables [diagnoser.channels.<name>]")
    flat: dict[str, Any] = {}
    extras: list[tuple[str, DetectorConfig]] = []
    for name, table in tables.items():
        here = f"{where}.{name}"
        if name == "clog":  # the v2 clog channel: its ratio and detector threshold
            if not isinstance(table, Mapping):
                raise ValueError(f"{here}: expected a table")
            unknown = sorted(set(table) - set(_CLOG_KEYS))
            if unknown:
                raise ValueError(f"{here}.{unknown[0]}: unknown key "
                                 f"(keys: {', '.join(_CLOG_KEYS)})")
            if "ratio" in table:
                flat["clog_ratio"] = table["ratio"]
            dets = table.get("detectors", {})
            if not isinstance(dets, Mapping):
                raise ValueError(f"{here}.detectors: expected tables "
                                 f"[...clog.detectors.variance_drop]")
            flat.update(_v2_detector_tables(name, dets, here))
            continue
        if name not in BUILTIN_CHANNELS:
            raise ValueError(f"{here}: unknown channel {name!r} "
                             f"(channels: {', '.join(BUILTIN_CHANNELS)}, clog)")
        if not isinstance(table, Mapping):
            raise ValueError(f"{here}: expected a table")
        unknown = sorted(set(table) - set(_CHANNEL_KEYS))
        if unknown:
            raise ValueError(f"{here}.{unknown[0]}: unknown key "
                             f"(keys: {', '.join(_CHANNEL_KEYS)})")
        i = BUILTIN_CHANNELS.index(name) + 1
        residual = table.get("residual", BUILTIN_RESIDUALS[name])
        if residual != BUILTIN_RESIDUALS[name]:
            raise ValueError(f"{here}.residual: channel {name} is the residual "
                             f"{BUILTIN_RESIDUALS[name]!r}, got {residual!r}")
        if "whitening" in table:
            w = table["whitening"]
            if not isinstance(w, (list, tuple)) or len(w) > 2:
                raise ValueError(f"{here}.whitening: expected at most two AR coefficients "
                                 f"[a1, a2], got {w!r}")
            w = [*w, 0.0, 0.0][:2]
            flat[f"{name}_ar1"], flat[f"{name}_ar2"] = w
        if "threshold" in table:
            flat[f"gamma{i}"] = table["threshold"]
        if "sigma" in table:
            flat[f"{name}_sigma"] = table["sigma"]
        detectors = table.get("detectors", ())
        if isinstance(detectors, Mapping):  # v2: [diagnoser.channels.rN.detectors.<name>]
            flat.update(_v2_detector_tables(name, detectors, here))
            detectors = ()
        primary_seen = False
        for k, entry in enumerate(detectors):
            at = f"{here}.detectors[{k}]"
            if not isinstance(entry, Mapping) or "kind" not in entry \
                    or "threshold" not in entry:
                raise ValueError(f"{at}: expected a table with kind and threshold")
            opts = {key: v for key, v in entry.items() if key not in ("kind", "threshold")}
            try:
                det = DetectorConfig(entry["kind"], entry["threshold"], tuple(opts.items()))
            except ValueError as exc:
                raise ValueError(f"{at}.{exc}") from None
            if det.kind == PRIMARY_KIND and not primary_seen:
                primary_seen = True
                p = det.params()
                for key, option, value in ((f"gamma{i}", None, det.threshold),
                                           ("glrt_window", "window", p.window),
                                           ("null_scale", "null_scale", p.null_scale)):
                    if option is not None and option not in opts:
                        continue  # not given: the shared value stays
                    if key in flat and flat[key] != value:
                        raise ValueError(f"{at}: {key} = {value!r} differs from "
                                         f"{flat[key]!r} given before (shared by all "
                                         f"channels)")
                    flat[key] = value
            else:
                extras.append((name, det))
    return flat, tuple(extras)


def detectors_to_json(pairs: Any) -> str:
    """Canonical JSON of (channel, DetectorConfig) pairs ("" for none)."""
    pairs = tuple(pairs)
    if not pairs:
        return ""
    out = []
    for pair in pairs:
        if not (isinstance(pair, (tuple, list)) and len(pair) == 2
                and isinstance(pair[1], DetectorConfig)):
            raise ValueError(f"extra_detectors: expected (channel, DetectorConfig) pairs, "
                             f"got {pair!r}")
        name, det = pair
        out.append([name, {"kind": det.kind, "threshold": det.threshold,
                           **{k: list(v) if isinstance(v, tuple) else v
                              for k, v in det.options}}])
    return json.dumps(out, sort_keys=True, separators=(",", ":"))


def detectors_from_json(text: str, where: str) -> tuple[tuple[str, DetectorConfig], ...]:
    """The (channel, DetectorConfig) pairs of :func:`detectors_to_json`'s text; ValueError
    naming ``where``, the entry and the field for anything malformed."""
    if not text:
        return ()
    try:
        entries = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ValueError(f"{where}: not valid JSON ({exc})") from None
    if not isinstance(entries, list):
        raise ValueError(f"{where}: expected a list of [channel, detector] pairs")
    out = []
    for k, entry in enumerate(entries):
        at = f"{where}[{k}]"
        if not (isinstance(entry, list) and len(entry) == 2 and isinstance(entry[1], dict)
                and "kind" in entry[1] and "threshold" in entry[1]):
            raise ValueError(f"{at}: expected [channel, {{kind, threshold, ...}}]")
        name, spec = entry
        if name not in BUILTIN_CHANNELS:
            raise ValueError(f"{at}: unknown channel {name!r} "
                             f"(channels: {', '.join(BUILTIN_CHANNELS)})")
        opts = {key: v for key, v in spec.items() if key not in ("kind", "threshold")}
        try:
            out.append((name, DetectorConfig(spec["kind"], spec["threshold"],
                                             tuple(opts.items()))))
        except ValueError as exc:
            raise ValueError(f"{at}.{exc}") from None
    return tuple(out)
