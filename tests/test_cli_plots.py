"""The cosim and replay figures show every statistic the alarm logic uses (g1, g2, g3, each
with its threshold) on a log axis limited to the useful range, and mark a loss of control."""

import numpy as np
import pytest

from airspeed_fdi.statistic_panels import statistic_range

GAMMAS = (3000.0, 100.0, 120.0)


def _capture(monkeypatch, module):
    """Replace ``module.save`` so the figure is kept for inspection instead of written."""
    figures = []

    def keep(fig, path, **_):
        figures.append(fig)
        return path

    monkeypatch.setattr(module, "save", keep)
    return figures


def _statistic_axes(fig):
    return [ax for ax in fig.axes if ax.get_yscale() == "log"]


def test_statistic_range_spans_the_thresholds():
    bottom, top = statistic_range(GAMMAS, 0.5)
    assert bottom == pytest.approx(100.0 * 0.5 * 1e-3)
    assert top == pytest.approx(3000.0 * 1e2)
    assert statistic_range((np.inf, 0.0, np.nan), 0.5) == (1e-2, 1e4)


def _cosim_columns():
    t = np.round(np.arange(0, 300.1, 0.1), 9)
    g = np.where(t > 150, 10.0 ** np.minimum((t - 150) * 3, 206), 1.0 + np.abs(np.sin(t)))
    return {"time": t, "v_pitot": 20 + 0 * t, "r1": np.sin(t), "r2": np.cos(t), "r3": 0 * t,
            "g1": g, "g2": 0.5 * g, "g3": 0.1 * g, "alarm": (t > 155).astype(float),
            "fault_active": (t > 150).astype(float),
            "loss_of_control": (t > 200).astype(float),
            "fault_code": np.where(t > 155, 1, 0), "adaptation_hold": 0 * t}


def test_cosim_figure_has_g1_g2_g3_clipped_and_loss_of_control(monkeypatch, tmp_path):
    from airspeed_fdi.cosim import plot

    figures = _capture(monkeypatch, plot)
    plot.plot_cosim(_cosim_columns(), tmp_path / "c.png", gammas=GAMMAS, hold_fraction=0.5,
                    alarm_rule="two_of_three")
    (fig,) = figures
    axes = _statistic_axes(fig)
    assert len(axes) == 3
    bottom, top = statistic_range(GAMMAS, 0.5)
    for i, ax in enumerate(axes, 1):
        labels = [line.get_label() for line in ax.get_lines()]
        assert any(label.startswith(f"g{i} (R{i}") for label in labels), labels
        assert f"alarm gamma{i} = {GAMMAS[i - 1]:.4g}" in labels
        assert f"hold 0.5 gamma{i}" in labels
        lo, hi = ax.get_ylim()
        assert lo == pytest.approx(bottom) and hi <= 1.5 * top  # not 1e206
        data = ax.get_lines()[0].get_ydata()
        assert np.nanmax(data) <= top
    legend = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert "loss of control at 200.1 s: outputs held" in legend
    assert "loss of control 200.1 s" in fig.axes[0].get_title(loc="left")
    assert fig.axes[2].get_title(loc="right") == "alarm: any two of g1..g3"


def test_replay_figure_has_g1_g2_g3_with_their_thresholds(monkeypatch, tmp_path):
    from airspeed_fdi.config import DiagnoserConfig
    from airspeed_fdi.logs import plot
    from airspeed_fdi.logs.replay import replay
    from airspeed_fdi.logs.table import LogTelemetry, ReadReport
    from airspeed_fdi.signals import TELEMETRY_NAMES
    from airspeed_fdi.synthetic import synthetic_flight

    tr = synthetic_flight(duration=120.0, seed=2)
    log = LogTelemetry({k: tr[k] for k in TELEMETRY_NAMES},
                       ReadReport(path="x.csv", format="csv", rate_hz=10.0))
    config = DiagnoserConfig(gamma3=250.0)
    result = replay(log, config)
    figures = _capture(monkeypatch, plot)
    plot.plot_replay(result, tmp_path / "r.png", title="t")
    (fig,) = figures
    axes = _statistic_axes(fig)
    assert len(axes) == 3
    for i, ax in enumerate(axes, 1):
        labels = [line.get_label() for line in ax.get_lines()]
        gamma = (config.gamma1, config.gamma2, config.gamma3)[i - 1]
        assert f"alarm gamma{i} = {gamma:.4g}" in labels, labels
        assert any(label.startswith(f"g{i} (R{i}") for label in labels)
