"""Diagnoser and GLRT kernel speed against an earlier revision of the package, in one run.

    .venv/bin/python benchmarks/bench_kernels.py [--baseline-rev c93ed56] [--hours 1]
        [--repeats 5]

The earlier revision's ``airspeed_fdi/`` is unpacked from git (``git archive``) into a
temporary folder; a plant flight (the first fault-free hour of the evaluation mix of
``models/campaigns/full.toml``, light turbulence) is flown once and saved.  Then, ``--repeats``
times and alternating, a fresh process of each revision (this checkout, the baseline) runs
on that telemetry, pinned to one core, after a warm-up (numba caches loaded):

* ``Diagnoser.run`` with the paper's scheme (``DiagnoserConfig()``, null scale "h1") and with
  "ours": ``models/diagnoser_banshee.toml`` as of the baseline revision (which both
  revisions read; at c93ed56 null scale "refit"), or ``--ours-config`` [samples per CPU
  second];
* the GLRT kernel alone (``glrt_update_into``) on the three prewhitened residuals of each
  scheme's run [CPU microseconds per update].

and, in this one process, both revisions' GLRT kernels alternately on the same residual
streams (the baseline's module loaded from the unpacked file), their outputs compared bit
for bit: the steadiest comparison on a loaded machine.

It also checks that both revisions give the same outputs (every Real output to 1e-9
relative, the discrete ones exactly) and prints how many differ at all (bit for bit).
Ranges are over the repeats; each repeat's speed-up is new / baseline of that repeat.  The
load average is printed with each repeat (the machine is shared).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
OURS = ROOT / "models" / "presets" / "paper_banshee.toml"

#: what each process runs (its own airspeed_fdi first on sys.path): JSON on stdout
CHILD = r"""
import json, os, sys, time
sys.path.insert(0, sys.argv[1])
import numpy as np
if hasattr(os, "sched_setaffinity"):
    os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
import numba
from airspeed_fdi import Diagnoser, DiagnoserConfig, _glrt_kernel as gk
from airspeed_fdi.whitening import ARWhitener
assert Diagnoser.__module__ and os.path.dirname(gk.__file__).startswith(sys.argv[1]), gk.__file__
data = dict(np.load(sys.argv[2]))
out_path = sys.argv[3]
tel = {k[4:]: v for k, v in data.items() if k.startswith("tel:")}
schemes = {"paper": DiagnoserConfig(), "ours": DiagnoserConfig.from_toml(sys.argv[4])}

@numba.njit
def glrt_loop(e, n_win, refit):
    buf = np.zeros(n_win); z = np.empty(n_win); a = np.empty(n_win)
    x0 = 0.0; beta = 0.0; n = 0; head = 0; acc = 0.0
    for k in range(e.size):
        buf[head] = e[k]
        head = head + 1 if head + 1 < n_win else 0
        if n < n_win:
            n += 1
        if n < 3:
            continue
        _, x0, beta, _, lg = gk.glrt_update_into(buf, n, x0, beta, refit, z, a)
        acc += lg
    return acc

res = {"load": os.getloadavg()[0]}
saved = {}
for name, cfg in schemes.items():
    warm = {k: v[:3000] for k, v in tel.items()}
    Diagnoser(cfg).run(warm, dt=0.1)
    best = float("inf")
    for _ in range(2):
        c0 = time.process_time()
        out = Diagnoser(cfg).run(tel, dt=0.1)
        best = min(best, time.process_time() - c0)
    res[name + "_run_samples_per_cpu_s"] = tel["time"].size / best
    for k, v in out.items():
        saved[name + ":" + k] = np.asarray(v)
    fed = out["time"] > cfg.settle_time
    streams = []
    for j, c in enumerate(((cfg.r1_ar1, cfg.r1_ar2), (cfg.r2_ar1, cfg.r2_ar2),
                           (cfg.r3_ar1, cfg.r3_ar2))):
        w = ARWhitener(c)
        streams.append(np.array([w.update(x) for x in out["r%d" % (j + 1)][fed].tolist()]))
    refit = cfg.null_scale == "refit"
    glrt_loop(streams[0][:200], cfg.glrt_window, refit)
    best = float("inf")
    for _ in range(2):
        c0 = time.process_time()
        for e in streams:
            glrt_loop(e, cfg.glrt_window, refit)
        best = min(best, time.process_time() - c0)
    res[name + "_glrt_us_per_update"] = best / sum(e.size for e in streams) * 1e6
np.savez(out_path, **saved)
print(json.dumps(res))
"""


def span(values: list[float], fmt: str = ",.0f") -> str:
    return f"{format(min(values), fmt)}-{format(max(values), fmt)}"


def unpack_revision(rev: str, dest: Path) -> Path:
    """``airspeed_fdi/`` of git revision ``rev`` under ``dest`` (returns ``dest``)."""
    dest.mkdir(parents=True, exist_ok=True)
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", rev, "airspeed_fdi"],
                             check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(dest)], input=archive, check=True)
    return dest


def flight(hours: float, path: Path) -> int:
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from bench_campaign import campaign_tasks

    from airspeed_fdi.campaign.backend import make_flight

    _, tasks = campaign_tasks(max(hours, 1.0))
    task = next(t for t in tasks if t.kind == "h0")
    if hours < task.hours:
        import dataclasses
        task = dataclasses.replace(task, duration_s=3600.0 * hours)
    tel = make_flight(task).telemetry
    np.savez(path, **{f"tel:{k}": np.asarray(v) for k, v in tel.items()})
    return int(tel["time"].size)


def residual_streams(saved: Path) -> dict[str, np.ndarray]:
    """The prewhitened r1..r3 of each scheme's run (what its GLRTs were fed after settling)."""
    from airspeed_fdi import DiagnoserConfig
    from airspeed_fdi.whitening import ARWhitener

    data = np.load(saved)
    out = {}
    for scheme, cfg in (("paper", DiagnoserConfig()), ("ours", DiagnoserConfig.from_toml(OURS))):
        fed = data[f"{scheme}:time"] > cfg.settle_time
        for j, c in enumerate(((cfg.r1_ar1, cfg.r1_ar2), (cfg.r2_ar1, cfg.r2_ar2),
                               (cfg.r3_ar1, cfg.r3_ar2))):
            w = ARWhitener(c)
            out[f"{scheme}{j + 1}"] = np.array(
                [w.update(x) for x in data[f"{scheme}:r{j + 1}"][fed].tolist()])
    return out


def compare(new: Path, old: Path) -> tuple[float, int, int]:
    """(largest relative difference of Real outputs, values differing at all, values) over
    the outputs both revisions have."""
    from airspeed_fdi.signals import BY_NAME

    a, b = np.load(new), np.load(old)
    worst, differ, total = 0.0, 0, 0
    for key in sorted(set(a.files) & set(b.files)):  # outputs both revisions have
        x, y = a[key], b[key]
        name = key.split(":", 1)[1]
        total += x.size
        differ += int(np.sum(~((x == y) | (np.isnan(x) & np.isnan(y)))))
        if name in BY_NAME and BY_NAME[name].kind != "Real":
            if not np.array_equal(x, y):
                raise SystemExit(f"{key}: discrete output differs from the baseline")
            continue
        ok = np.isfinite(y) & (y != 0)
        if ok.any():
            worst = max(worst, float(np.max(np.abs(x[ok] - y[ok]) / np.abs(y[ok]))))
    return worst, differ, total


def same_process_glrt(old_root: Path, streams: dict[str, np.ndarray], repeats: int
                      ) -> tuple[list[float], list[float], int, int]:
    """Both GLRT kernels in this process, alternating: (new, old CPU-us per update per
    repeat, updates whose outputs differ, updates)."""
    import importlib.util
    import time

    import numba

    from airspeed_fdi import _glrt_kernel as new_gk

    spec = importlib.util.spec_from_file_location(
        "baseline_glrt_kernel", old_root / "airspeed_fdi" / "_glrt_kernel.py")
    old_gk = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(old_gk)

    def make(gk: Any) -> Any:
        upd = gk.glrt_update_into

        @numba.njit
        def loop(e, n_win, refit, out):  # noqa: ANN001, ANN202
            buf = np.zeros(n_win)
            z = np.empty(n_win)
            a = np.empty(n_win)
            x0 = 0.0
            beta = 0.0
            n = 0
            head = 0
            for k in range(e.size):
                buf[head] = e[k]
                head = head + 1 if head + 1 < n_win else 0
                if n < n_win:
                    n += 1
                if n < 3:
                    continue
                st, x0, beta, b0, lg = upd(buf, n, x0, beta, refit, z, a)
                out[k, 0] = st
                out[k, 1] = x0
                out[k, 2] = beta
                out[k, 3] = b0
                out[k, 4] = lg
            return 0
        return loop

    loops = {"new": make(new_gk), "old": make(old_gk)}
    outs = {k: {name: np.zeros((e.size, 5)) for name, e in streams.items()} for k in loops}
    times: dict[str, list[float]] = {"new": [], "old": []}
    n_upd = sum(e.size for e in streams.values())
    for r in range(repeats + 1):  # the first round compiles
        for k in (("new", "old") if r % 2 == 0 else ("old", "new")):
            c0 = time.process_time()
            for name, e in streams.items():
                loops[k](e, 25, name.startswith("ours"), outs[k][name])
            if r:
                times[k].append((time.process_time() - c0) / n_upd * 1e6)
    differ = sum(int(np.sum(np.any(outs["new"][m] != outs["old"][m], axis=1)))
                 for m in streams)
    return times["new"], times["old"], differ, n_upd


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--baseline-rev", default="c93ed56",
                   help="git revision of the baseline (default: before this kernel work)")
    p.add_argument("--hours", type=float, default=1.0, help="flight length [h]")
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--ours-config", type=Path, default=None,
                   help="the second scheme's TOML (default: models/diagnoser_banshee.toml of "
                        "the baseline revision)")
    args = p.parse_args()
    global OURS
    with tempfile.TemporaryDirectory(prefix="bench_kernels_") as d:
        d = Path(d)
        old_root = unpack_revision(args.baseline_rev, d / "old")
        if args.ours_config is not None:
            OURS = args.ours_config.resolve()
        else:
            OURS = d / "ours.toml"
            OURS.write_bytes(subprocess.run(
                ["git", "-C", str(ROOT), "show", f"{args.baseline_rev}:models/"
                 "diagnoser_banshee.toml"], check=True, capture_output=True).stdout)
        n = flight(args.hours, d / "flight.npz")
        roots = {"new": ROOT, "baseline": old_root}
        runs: dict[str, list[dict[str, float]]] = {k: [] for k in roots}
        for r in range(args.repeats):
            for label, root in (roots.items() if r % 2 == 0 else reversed(roots.items())):
                out = subprocess.run([sys.executable, "-c", CHILD, str(root),
                                      str(d / "flight.npz"), str(d / f"{label}.npz"),
                                      str(OURS)], check=True, capture_output=True, text=True,
                                     env={**os.environ, "PYTHONPATH": str(root)})
                runs[label].append(json.loads(out.stdout.strip().splitlines()[-1]))
            print(f"repeat {r + 1}: load {runs['new'][-1]['load']:.1f}", flush=True)
        worst, differ, total = compare(d / "new.npz", d / "baseline.npz")
        streams = residual_streams(d / "new.npz")
        g_new, g_old, g_differ, g_n = same_process_glrt(old_root, streams, args.repeats)
    print(f"\nDiagnoser on a {args.hours:g} h plant flight ({n} samples), one core, this "
          f"checkout vs {args.baseline_rev}, {args.repeats} alternating fresh processes "
          "(ranges)")
    for scheme in ("paper", "ours"):
        for key, unit, fmt in (("run_samples_per_cpu_s", "samples/CPU-s", ",.0f"),
                               ("glrt_us_per_update", "CPU-us per GLRT update", ".2f")):
            new = [x[f"{scheme}_{key}"] for x in runs["new"]]
            old = [x[f"{scheme}_{key}"] for x in runs["baseline"]]
            gain = [(a / b if key.startswith("run") else b / a) for a, b in
                    zip(new, old, strict=True)]
            print(f"  {scheme:>5} {unit:>24}: new {span(new, fmt)}, baseline "
                  f"{span(old, fmt)}; speed-up {span(gain, '.2f')}x (median "
                  f"{statistics.median(gain):.2f})")
    print(f"  outputs vs the baseline: {differ} of {total} values differ at all, largest "
          f"relative difference {worst:.1e} (discrete outputs equal)")
    gain = [b / a for a, b in zip(g_new, g_old, strict=True)]
    print(f"  GLRT kernels in one process, alternating, both schemes' residuals ({g_n} "
          f"updates): new {span(g_new, '.2f')}, baseline {span(g_old, '.2f')} CPU-us per "
          f"update; speed-up {span(gain, '.2f')}x (median {statistics.median(gain):.2f}); "
          f"updates with any output different: {g_differ}")
    return 0 if worst <= 1e-9 else 1


if __name__ == "__main__":
    raise SystemExit(main())
