"""A step-able simulator whose step is compiled: :class:`CompiledAircraftSim`.

Same interface as :class:`~airspeed_fdi.plant.flight.AircraftSim` (``step``, ``sample``,
``done``, ``time``, ``loss_of_control_*``, pickling), but each ``step`` runs the per-sample
code of the whole-flight kernel (:func:`airspeed_fdi.plant.kernel._one_step`) once, so a
sample costs a few microseconds instead of tens. The samples equal those of
:class:`AircraftSim` (and of :func:`~airspeed_fdi.plant.flight.simulate_flight`) bit for bit
(tested): the random numbers come from the same generators with the same calls, drawn per
block as the Python step does.

The simulation state lives in small float arrays (autopilot, pitot line, GPS, roll monitor);
the Python model objects (``autopilot``, ``sensors``) keep their initial state.

``sample`` (the dict of telemetry and truth) is built when it is read, once per sample:
:meth:`CompiledAircraftSim.advance_sample` steps without building it and
:meth:`~CompiledAircraftSim.sample_values` gives the kernel's outputs as a list, which is
what an FMU needs per step (the dict of 45 entries cost as much as the compiled step).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from airspeed_fdi.plant import backend as backends
from airspeed_fdi.plant import kernel
from airspeed_fdi.plant import sensors as sens
from airspeed_fdi.plant.conditions import disturbance_truth
from airspeed_fdi.plant.flight import BLOCK_SAMPLES, AircraftSim
from airspeed_fdi.plant.scenario import Scenario


class CompiledAircraftSim(AircraftSim):
    """:class:`AircraftSim` with a compiled ``step`` (see module docstring); needs numba."""

    #: the names of :meth:`sample_values`, in order
    SAMPLE_VALUE_KEYS = kernel.OUT_KEYS

    def __init__(self, scenario: Scenario) -> None:
        if backends.resolve(scenario.flight.backend) != "numba":
            raise ValueError(f"{scenario.source} [flight] backend: CompiledAircraftSim needs "
                             "the numba backend (numba installed and backend 'auto' or "
                             f"'numba'), got {scenario.flight.backend!r}")
        self._init_models(scenario)
        cfg = kernel.config_array(self)
        self._cfg = cfg
        st = np.zeros(kernel.N_S)
        st[kernel.S_AP:kernel.S_PIT] = (float(self.autopilot.wp), self.autopilot.integral,
                                        self.autopilot.v_filt)
        st[kernel.S_PIT] = st[kernel.S_PIT + 1] = cfg[kernel.C_P_T0]
        self._state = st
        # the model parameters as an array for the per-sample call: numba unboxes a tuple of
        # 34 floats element by element (~1 us a call), an array in one step; same values
        self._params = np.array(self.params, dtype=np.float64)
        self._block_steps = BLOCK_SAMPLES * self.nsub
        self._end_time = self.scenario.flight.duration_s - 1e-9
        self._buf = np.zeros((self.sensors.gps_delay + 1, 4))
        self._out = np.zeros((len(kernel.OUT_KEYS), 2))  # previous sample, new sample
        self._noise = np.empty((0, sens.N_ROWS))
        self._ni = 0
        self._fault_u = np.zeros(0)
        self._fj = 0
        self._new_block()
        self._fault_spikes = self.faults.type == "pitot_spikes"
        row = self._next_row()
        self._refill_fault_draws()
        self._fj, code = kernel.compiled("_first_sample")(
            cfg, self.params, self.y, self._dist2, self._noise[row], self._fault_u,
            self._state, self._buf, self._out)
        self._sample_dict: dict[str, Any] | None = None  #: ``sample``, once built
        self._sample_done: bool | None = None  #: its "done" entry (None: no entry)
        self._truth_at = (self._dist, self._envelope, 0)  #: where its disturbance truth is
        if code:
            self._finish(kernel.REASONS[code])

    @property
    def sample(self) -> dict[str, Any]:
        """The last sample (telemetry and truth names, as :attr:`AircraftSim.sample`),
        built on first use."""
        s = self._sample_dict
        if s is None:
            s = self._sample_dict = self._sample()
            if self._sample_done is not None:
                s["done"] = self._sample_done
        return s

    @sample.setter
    def sample(self, value: dict[str, Any]) -> None:
        self._sample_dict = value

    def sample_values(self) -> list[float]:
        """The last sample's kernel outputs, in :data:`kernel.OUT_KEYS` order (Booleans as
        0.0 / 1.0; no disturbance truth): the floats ``sample`` holds, without the dict."""
        return self._out[:, 1].tolist()

    def step(self, speed_hold_enable: bool = True) -> dict[str, Any]:
        """:meth:`AircraftSim.step`, compiled: the same sample bit for bit."""
        if not self.advance_sample(speed_hold_enable):
            return {**self.sample, "done": True}
        return self.sample

    def advance_sample(self, speed_hold_enable: bool = True) -> bool:
        """:meth:`step` without building the sample: True when a new sample was measured,
        False on a finished flight or a non-finite state (``sample`` then holds the last
        one; ``done`` is set)."""
        if self.done:
            return False
        self.speed_hold = speed_hold = bool(speed_hold_enable)
        nsub = self.nsub
        if self._kb + nsub > self._block_steps:
            self._block_start += self._block_steps
            self._kb = 0
            self._new_block()
        row = self._next_row()
        if self._fault_spikes:
            self._refill_fault_draws()
        k_sample, kb = self.k_sample, self._kb
        y_new, self._fj, code = _one_step()(
            self._cfg, self._params, self.y, k_sample, speed_hold, self._dist2, kb,
            self._noise, row, self._fault_u, self._fj, self._state, self._buf, self._out)
        self._kb = kb = kb + nsub
        self.k_sample = k_sample = k_sample + 1
        self.time = k_sample * self.sample_time
        if code == kernel.R_NONFINITE:  # nothing measured: out[:, 1] is the last sample
            self._finish(kernel.REASONS[code])
            return False
        self.y = y_new
        self._sample_dict = None
        self._truth_at = (self._dist, self._envelope, kb - 1)
        if code:
            self._finish(kernel.REASONS[code])
        if self.time >= self._end_time:
            self.done = True
        self._sample_done = self.done
        return True

    # ---------------------------------------------------------------- helpers
    def _new_block(self) -> None:
        super()._new_block()
        self._dist2 = np.stack(self._dist)  # (6, n): one argument for the compiled step

    def _sample(self) -> dict[str, Any]:
        s = dict(zip(kernel.OUT_KEYS, self._out[:, 1].tolist(), strict=True))
        s["gps_valid"] = s["gps_valid"] != 0.0
        s["fault_active"] = s["fault_active"] != 0.0
        s.update(self._disturbance_truth())
        return s

    def _disturbance_truth(self) -> dict[str, float | bool]:
        """The disturbance truth of the last measured sample (its block and index were
        kept: the block may have been replaced since)."""
        dist, envelope, k = self._truth_at
        k = max(k, 0)
        return disturbance_truth(float(dist[0][k]), float(dist[1][k]), float(dist[2][k]),
                                 envelope[k], self.turbulence.sigmas[0])

    def __setstate__(self, state: dict[str, Any]) -> None:
        if "sample" in state:  # pickled before ``sample`` was built on use
            state = {**state, "_sample_dict": state["sample"], "_sample_done": None}
            state.pop("sample")
            state.setdefault("_truth_at", (state["_dist"], state["_envelope"],
                                           state["_kb"] - 1))
            state.setdefault("_params", np.array(state["params"], dtype=np.float64))
            state.setdefault("_block_steps", BLOCK_SAMPLES * state["nsub"])
            state.setdefault("_end_time", state["scenario"].flight.duration_s - 1e-9)
        super().__setstate__(state)


    def _next_row(self) -> int:
        """Index in ``_noise`` of the next row of sensor noise, drawn in
        Sensors._next_noise's blocks."""
        if self._ni >= len(self._noise):
            rng = self.sensors.rng
            block = rng.standard_normal((sens.N_ROWS, sens.BLOCK_SAMPLES))
            block[sens.N_OUTAGE] = rng.random(sens.BLOCK_SAMPLES)
            self._noise = np.ascontiguousarray(block.T)
            self._ni = 0
        self._ni += 1
        return self._ni - 1

    def _refill_fault_draws(self) -> None:
        """Keep two unused uniforms of the spike fault's stream ahead (same stream order)."""
        if not self._fault_spikes or len(self._fault_u) - self._fj >= 2:
            return
        self._fault_u = np.concatenate([self._fault_u[self._fj:],
                                        self.faults.rng.random(1024)])
        self._fj = 0


def _one_step() -> Any:
    """The compiled :func:`kernel._one_step` (looked up once per process)."""
    global _ONE_STEP
    if _ONE_STEP is None:
        _ONE_STEP = kernel.compiled("_one_step")
    return _ONE_STEP


_ONE_STEP: Any = None
