"""ctypes binding of the native core (adf_core.c), for the equality tests and benchmarks.

``NativeCore.compile(dest)`` builds ``libadf_core.so`` from the sources beside this file with
the system C compiler; the component structs are mirrored here field for field (adf_core.h is
the authority: a layout test compares ``ctypes.sizeof`` with the library's own sizes).
"""

from __future__ import annotations

import ctypes as C
import math
import shutil
import subprocess
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
CORE_SOURCES = (HERE / "adf_core.c",)
CORE_HEADERS = (HERE / "adf_core.h",)
OPT_FLAGS = ("-O2", "-ffp-contract=off")  #: as build.OPT_FLAGS (the shipped FMUs)
MAX_GLR, MAX_VD, MAX_SLOPE, MAX_JUMP, MAX_DRIFT = 2048, 1024, 1024, 64, 4096
GLR_RING = MAX_GLR + 64  #: adf_core.h ADF_GLR_RING
D = C.c_double
I = C.c_int  # noqa: E741 - the C type


class Ekf(C.Structure):
    _fields_ = [(n, D) for n in ("q_vw", "q_psiw", "q_a", "r", "v_w", "psi_w", "a", "p00",
                                 "p01", "p02", "p11", "p12", "p22", "innovation",
                                 "innovation_var", "v_gps2air")] + \
        [("last_update_skipped", I), ("gated", I)]


class Observer(C.Structure):
    _fields_ = [(n, D) for n in ("mass", "wing_area", "gain", "adaptation_gain", "sqrt_ga",
                                 "tnn_per_rho", "tnu_per_rho")] + \
        [(n, I) for n in ("model", "initialised", "last_substeps")] + \
        [(n, D) for n in ("u_hat", "theta_uu", "theta_uualpha", "v_thrust", "innovation")]


class Whitener(C.Structure):
    _fields_ = [("a", D * 2), ("past", D * 2), ("count", I)]


class Slope(C.Structure):
    _fields_ = [(n, I) for n in ("window", "head", "n", "since")] + \
        [(n, D) for n in ("slope", "level", "t_ref", "st", "stt", "sr", "str_")] + \
        [("t", D * MAX_SLOPE), ("r", D * MAX_SLOPE)]


class Glr(C.Structure):
    _fields_ = [(n, I) for n in ("window", "robust", "count", "onset", "base", "tail",
                                 "rebase", "since", "zeros")] + \
        [(n, D) for n in ("sigma", "huber_c", "statistic", "estimate", "tail_c", "tail_d",
                          "sp", "st", "sx", "stx", "num0", "ls0")] + \
        [(n, D * MAX_GLR) for n in ("sig", "den", "scale", "w")] + \
        [(n, D * GLR_RING) for n in ("num", "ls")]


class Jump(C.Structure):
    _fields_ = [(n, I) for n in ("persist", "reference", "count", "onset")] + \
        [(n, D) for n in ("sigma", "statistic", "estimate")] + \
        [("window", D * (2 * MAX_JUMP))]


class Drift(C.Structure):
    _fields_ = [(n, I) for n in ("average", "horizon", "reference", "count", "onset",
                                 "head")] + \
        [(n, D) for n in ("sigma", "statistic", "estimate")] + \
        [("window", D * (2 * MAX_DRIFT))]


class Gust(C.Structure):
    _fields_ = [(n, D) for n in ("tau", "sigma_ref", "clip", "power", "last", "statistic",
                                 "estimate")] + [("difference", I), ("has_last", I)]


class VDrop(C.Structure):
    _fields_ = [(n, I) for n in ("window", "min_samples", "block", "difference", "external",
                                 "count", "n_acc", "onset", "has_last", "has_ref_last")] + \
        [(n, D) for n in ("sigma_ref", "reference_tau", "freeze_llr", "reference_gain",
                          "reference_clip", "acc",
                          "ref_acc", "last", "ref_last", "reference_power", "statistic",
                          "estimate")] + [("sq", D * MAX_VD), ("ref_sq", D * MAX_VD)]


class Inputs(C.Structure):
    _fields_ = [(n, D) for n in ("v_pitot", "v_gps", "psi_gps", "theta", "n_prop", "alpha",
                                 "h_p")] + [("gps_valid", I)]


#: adf_outputs in C order, with the C type of each field
OUTPUT_FIELDS: tuple[tuple[str, Any], ...] = (
    *((n, D) for n in ("r1", "r2", "r3", "g1", "g2", "g3", "r4")),
    *((n, I) for n in ("alarm", "fault_code", "adaptation_hold", "normal_restored")),
    *((n, D) for n in ("wind_speed", "wind_dir", "pitot_scale", "u_hat", "theta_uu",
                       "v_gps2air", "v_thrust")),
    *((n, I) for n in ("d1", "d2", "d3", "input_ok")),
    *((n, D) for n in ("turbulence_factor", "isolation_confidence", "g_clog")),
    ("d_clog", I),
    *((n, D) for n in ("fault_size_r1", "fault_size_r2", "fault_size_r3")),
)


class Outputs(C.Structure):
    _fields_ = list(OUTPUT_FIELDS)


def compile_core(dest: Path, compiler: str | None = None, defines: dict[str, int] | None = None,
                 sources: tuple[Path, ...] = CORE_SOURCES) -> Path:
    """``dest/libadf_core.so`` from adf_core.c (the FMUs' flags, build.OPT_FLAGS; libm);
    ``defines``: preprocessor macros (``{"ADF_SIMD": 0}``: the scalar GLR loop);
    ``sources``: another copy of adf_core.c (the benchmark's baseline).  RuntimeError with
    the compiler's message on failure."""
    cc = compiler or shutil.which("gcc") or shutil.which("cc")
    if cc is None:
        raise RuntimeError("no C compiler (gcc/cc) found")
    dest.mkdir(parents=True, exist_ok=True)
    out = dest / "libadf_core.so"
    macros = [f"-D{k}={v}" for k, v in (defines or {}).items()]
    proc = subprocess.run([cc, "-std=c99", *OPT_FLAGS, *macros, "-Wall", "-Wextra", "-Werror",
                           "-pedantic", "-fPIC", "-shared", "-o", str(out),
                           *map(str, sources), "-lm"], capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"compiling the native core failed:\n{proc.stderr}")
    return out


#: entry points newer than some revisions a benchmark compares with (bound when present)
LATER = frozenset({"adf_jump_init", "adf_jump_reset", "adf_jump_update", "adf_drift_init",
                   "adf_drift_reset", "adf_drift_update", "adf_drift_reference",
                   "adf_pairwise_sum", "adf_detector_statistics"})


class NativeCore:
    """The loaded core library with typed entry points."""

    def __init__(self, library: Path) -> None:
        lib = self.lib = C.CDLL(str(library))
        P = C.POINTER
        sig = {
            "adf_isa_density": (D, [D]),
            "adf_inputs_ok": (I, [P(Inputs), D, D]),
            "adf_ekf_init": (None, [P(Ekf), P(D), D, P(D), P(D)]),
            "adf_ekf_update": (D, [P(Ekf), D, D, D, I, I, D]),
            "adf_observer_init": (None, [P(Observer), D, D, D, D, D, D, I, D, D, D]),
            "adf_observer_update": (I, [P(Observer), D, D, D, D, D, D, I, P(D)]),
            "adf_whitener_init": (None, [P(Whitener), D, D]),
            "adf_whitener_update": (D, [P(Whitener), D]),
            "adf_slope_init": (None, [P(Slope), I]),
            "adf_slope_update": (D, [P(Slope), D, D]),
            "adf_glr_init": (I, [P(Glr), I, D, P(D), I, D, I, P(D)]),
            "adf_glr_update": (D, [P(Glr), D]),
            "adf_jump_init": (I, [P(Jump), I, I, D]),
            "adf_jump_reset": (None, [P(Jump)]),
            "adf_jump_update": (D, [P(Jump), D]),
            "adf_drift_init": (I, [P(Drift), I, I, I, D]),
            "adf_drift_reset": (None, [P(Drift)]),
            "adf_drift_update": (D, [P(Drift), D]),
            "adf_drift_reference": (D, [P(Drift)]),
            "adf_pairwise_sum": (D, [P(D), C.c_long]),
            "adf_detector_statistics": (I, [C.c_void_p, P(D), I]),
            "adf_gust_init": (None, [P(Gust), D, D, D, I]),
            "adf_gust_update": (D, [P(Gust), D]),
            "adf_gust_factor": (D, [P(Gust)]),
            "adf_vdrop_init": (I, [P(VDrop), I, I, D, D, D, I, I, I, D, D]),
            "adf_vdrop_update": (D, [P(VDrop), D, D]),
            "adf_huber_information": (D, [D]),
            "adf_wrap_angle": (D, [D]),
            "adf_state_size": (C.c_size_t, []),
            "adf_config_size": (C.c_size_t, []),
            "adf_config_default": (None, [C.c_void_p]),
            "adf_config_set": (I, [C.c_void_p, C.c_char_p, D]),
            "adf_config_get": (I, [C.c_void_p, C.c_char_p, P(D)]),
            "adf_config_field": (C.c_char_p, [I]),
            "adf_init": (I, [C.c_void_p, C.c_void_p, C.c_char_p, C.c_size_t]),
            "adf_reset": (None, [C.c_void_p]),
            "adf_retune": (I, [C.c_void_p, C.c_void_p, C.c_char_p, C.c_size_t]),
            "adf_step": (I, [C.c_void_p, P(Inputs), D, P(Outputs), C.c_char_p, C.c_size_t]),
            "adf_run_trace": (C.c_long, [C.c_void_p, C.c_void_p, C.c_void_p, C.c_long, D,
                                         C.c_void_p, C.c_char_p, C.c_size_t]),
        }
        for name, (res, args) in sig.items():
            if name in LATER and not hasattr(lib, name):
                continue  # an older core (a benchmark's baseline revision)
            fn = getattr(lib, name)
            fn.restype = res
            fn.argtypes = args

    def config_fields(self) -> tuple[str, ...]:
        """The configuration fields the core knows, by their parameter names."""
        out, i = [], 0
        while (name := self.lib.adf_config_field(i)) is not None:
            out.append(name.decode())
            i += 1
        return tuple(out)


class NativeDiagnoser:
    """The whole native diagnoser (adf_state) driven from Python, one sample per ``step``."""

    def __init__(self, core: NativeCore, values: dict[str, float] | None = None) -> None:
        self.core = core
        lib = core.lib
        self._cfg = C.create_string_buffer(lib.adf_config_size())
        lib.adf_config_default(self._cfg)
        for name, value in (values or {}).items():
            if lib.adf_config_set(self._cfg, name.encode(), float(value)) != 0:
                raise ValueError(f"{name}: not a field of the native core")
        self._state = C.create_string_buffer(lib.adf_state_size())
        self._msg = C.create_string_buffer(256)
        rc = lib.adf_init(self._state, self._cfg, self._msg, 256)
        if rc != 0:
            raise ValueError(self._msg.value.decode())
        self._in = Inputs()
        self._out = Outputs()

    def retune(self, values: dict[str, float]) -> None:
        """Change tunable fields between steps (adf_retune, what the FMUs do when a tunable
        parameter is set): the others of ``values`` must keep their values; ValueError with
        the core's message for a field out of range."""
        lib = self.core.lib
        for name, value in values.items():
            if lib.adf_config_set(self._cfg, name.encode(), float(value)) != 0:
                raise ValueError(f"{name}: not a field of the native core")
        if lib.adf_retune(self._state, self._cfg, self._msg, 256) != 0:
            raise ValueError(self._msg.value.decode())

    def step(self, v_pitot: float, v_gps: float, psi_gps: float, theta: float, n_prop: float,
             alpha: float, h_p: float, gps_valid: bool, dt: float) -> dict[str, Any]:
        """One sample; the record as a dict (Booleans as bool)."""
        i = self._in
        i.v_pitot, i.v_gps, i.psi_gps, i.theta = v_pitot, v_gps, psi_gps, theta
        i.n_prop, i.alpha, i.h_p, i.gps_valid = n_prop, alpha, h_p, int(bool(gps_valid))
        rc = self.core.lib.adf_step(self._state, C.byref(i), dt, C.byref(self._out),
                                    self._msg, 256)
        if rc == 2:
            raise ValueError(self._msg.value.decode())
        o = self._out
        return {n: (getattr(o, n) if t is D else
                    (int(getattr(o, n)) if n == "fault_code" else bool(getattr(o, n))))
                for n, t in OUTPUT_FIELDS}

    def statistics(self) -> list[float]:
        """Every v2 detector's statistic over the turbulence factor now [nats], in the
        order of airspeed_fdi.v2_detector_names (adf_detector_statistics; with the
        adaptation drift on, r2.theta_drift last)."""
        out = (D * 12)()
        n = self.core.lib.adf_detector_statistics(self._state, out, 12)
        return list(out[:n])

    def run(self, telemetry: dict[str, Any], dt: float) -> dict[str, Any]:
        """A whole trace in one C call (adf_run_trace): every output as an array, the
        diagnoser's input names (``alpha`` 0 and ``gps_valid`` true when absent)."""
        import numpy as np

        names = ("v_pitot", "v_gps", "psi_gps", "theta", "n_prop", "alpha", "h_p")
        n = len(telemetry["v_pitot"])
        x = np.ascontiguousarray(np.stack([np.asarray(telemetry.get(k, np.zeros(n)), float)
                                           for k in names]))
        gps = np.ascontiguousarray(np.asarray(telemetry.get("gps_valid", np.ones(n)),
                                              dtype=np.intc))
        dtype = np.dtype([(name, np.float64 if t is D else np.intc)
                          for name, t in OUTPUT_FIELDS], align=True)
        assert dtype.itemsize == C.sizeof(Outputs)
        rec = np.zeros(n, dtype=dtype)
        done = self.core.lib.adf_run_trace(self._state, x.ctypes.data, gps.ctypes.data, n,
                                           dt, rec.ctypes.data, self._msg, 256)
        if done != n:
            raise ValueError(self._msg.value.decode())
        return {name: (rec[name] if t is D else
                       rec[name].astype(np.int64 if name == "fault_code" else bool))
                for name, t in OUTPUT_FIELDS}


def is_close(a: float, b: float, rel: float, abs_: float) -> bool:
    """math.isclose that also takes two NaNs as equal."""
    if math.isnan(a) and math.isnan(b):
        return True
    return math.isclose(a, b, rel_tol=rel, abs_tol=abs_)


_CHOICES = {"observer_model": ("one", "two"), "alarm_rule": ("paper", "two_of_three", "any")}


def core_values(core: NativeCore, config: Any) -> dict[str, float]:
    """The native core's fields from a DiagnoserConfig (choices as their codes)."""
    out = {}
    for name in core.config_fields():
        value = getattr(config, name)
        out[name] = _CHOICES[name].index(value) if name in _CHOICES else float(value)
    return out
