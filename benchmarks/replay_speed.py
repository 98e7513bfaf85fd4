"""What recording costs: a 300 s engagement flown plain, and flown, buffered and written.

One run, interleaved repetitions (plain, recorded, plain, recorded, ...), one CPU core:

- ``plain``: ``fly_engagement`` of a 300 s engagement (3,000 decision steps).
- ``recorded``: the same flight with the :class:`EngagementRecorder` as ``on_step``, then
  ``recorder.track()`` and ``write_rrd`` (the rerun recording), timed in parts; the ACMI
  export is timed on its own (it is optional).

Prints medians, the overhead (recorded minus plain) and the ratio recorded / plain, and exits 1
if the overhead of recording (buffer + rrd) reaches 1 s, the issue's bar. ``import rerun``
is a one-off cost per process (~0.6-0.9 s here), reported on its own line, measured first,
before anything else imports rerun.

``--compare-log`` also logs the same transforms and plots one ``rr.log`` call per frame
into a file, the slow path ``send_columns`` replaces, and prints the ratio.

    python benchmarks/replay_speed.py [--repeats 3] [--duration 300] [--compare-log]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

#: The issue's bar: recording a 300 s engagement adds under this many seconds.
MAX_OVERHEAD_S = 1.0
#: An engagement that lasts the whole time limit: two turning fighters never leave the arena.
BLUE, RED, START, SEED = "level_turn", "level_turn", "head_on", 0


def pin_to_one_core() -> str:
    try:
        core = sorted(os.sched_getaffinity(0))[-1]
        os.sched_setaffinity(0, {core})
        return f"pinned to CPU {core}"
    except (AttributeError, OSError):  # not Linux
        return "not pinned (no sched_setaffinity)"


def time_import_rerun() -> float:
    if "rerun" in sys.modules:
        return float("nan")
    t0 = time.perf_counter()
    import rerun  # noqa: F401

    return time.perf_counter() - t0


def per_frame_log(track, path: Path) -> float:
    """Seconds to log the aircraft transforms and the plots with one ``rr.log`` per frame."""
    import rerun as rr

    from flightcombat.replay.attitude import quat_enu_from_body
    from flightcombat.replay.rerun_writer import SEAT_PLOTS

    rec = rr.RecordingStream("flightcombat_bench", recording_id="per-frame-log",
                             send_properties=False)
    rec.set_log_time_enabled(False)
    rec.set_log_tick_enabled(False)
    rec.save(path)
    t0 = time.perf_counter()
    seats = []
    for s in track.seats:
        seats.append((s.seat, s.position_enu_m, quat_enu_from_body(s.roll_rad, s.pitch_rad,
                                                                   s.yaw_rad),
                      [(name, getattr(s, attr) * scale) for name, _, attr, scale in SEAT_PLOTS]))
    for k, t in enumerate(track.time_s.tolist()):
        rec.set_time("sim_time", duration=t)
        rec.set_time("step", sequence=k)
        for seat, pos, quat, plots in seats:
            rec.log(f"/world/aircraft/{seat}",
                    rr.Transform3D(translation=pos[k], quaternion=rr.Quaternion(xyzw=quat[k])))
            for name, values in plots:
                rec.log(f"/plots/{name}/{seat}", rr.Scalars(float(values[k])))
    rec.flush()
    rec.disconnect()
    return time.perf_counter() - t0


def columns_of_the_same(track, path: Path) -> float:
    """Seconds to send the same transforms and plots with ``send_columns``."""
    import rerun as rr

    from flightcombat.replay.attitude import quat_enu_from_body
    from flightcombat.replay.rerun_writer import SEAT_PLOTS

    rec = rr.RecordingStream("flightcombat_bench", recording_id="columns", send_properties=False)
    rec.set_log_time_enabled(False)
    rec.set_log_tick_enabled(False)
    rec.save(path)
    t0 = time.perf_counter()
    idx = [rr.TimeColumn("sim_time", duration=track.time_s),
           rr.TimeColumn("step", sequence=range(track.n_frames))]
    for s in track.seats:
        quat = quat_enu_from_body(s.roll_rad, s.pitch_rad, s.yaw_rad)
        rec.send_columns(f"/world/aircraft/{s.seat}", indexes=idx,
                         columns=rr.Transform3D.columns(translation=s.position_enu_m,
                                                        quaternion=quat))
        for name, _, attr, scale in SEAT_PLOTS:
            rec.send_columns(f"/plots/{name}/{s.seat}", indexes=idx,
                             columns=rr.Scalars.columns(scalars=getattr(s, attr) * scale))
    rec.flush()
    rec.disconnect()
    return time.perf_counter() - t0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--duration", type=float, default=300.0, help="time limit (s)")
    p.add_argument("--compare-log", action="store_true",
                   help="also time one rr.log call per frame against send_columns")
    args = p.parse_args(argv)
    import_s = time_import_rerun()  # first: nothing has imported rerun yet

    from flightcombat.envs import make_opponent
    from flightcombat.jsbsim_env.engagement import DogfightConfig, Engagement
    from flightcombat.jsbsim_env.runner import fly_engagement
    from flightcombat.replay import EngagementRecorder, write_acmi, write_rrd

    print(f"replay_speed: {pin_to_one_core()}; blue {BLUE} vs red {RED}, {START} start,"
          f" seed {SEED}, {args.duration:.0f} s limit")
    config = DogfightConfig(max_duration_s=args.duration)
    eng = Engagement(config)

    def fly(on_step=None):
        return fly_engagement(make_opponent(BLUE, config), make_opponent(RED, config), config,
                              seed=SEED, start=START, engagement=eng, on_step=on_step)

    warm = fly()  # fills the trim table, warms caches
    print(f"engagement: {warm.summary()} ({warm.steps} steps)")
    plain, flown, buffered, rrd, acmi = [], [], [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        first_write_s = None
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            fly()
            plain.append(time.perf_counter() - t0)

            rec = EngagementRecorder((BLUE, RED), seed=SEED)
            t0 = time.perf_counter()
            fly(rec)
            t1 = time.perf_counter()
            track = rec.track()
            t2 = time.perf_counter()
            write_rrd(track, out / "run.rrd")
            t3 = time.perf_counter()
            write_acmi(track, out / "run.acmi")
            t4 = time.perf_counter()
            flown.append(t1 - t0)
            buffered.append(t2 - t1)
            rrd.append(t3 - t2)
            acmi.append(t4 - t3)
            if first_write_s is None:
                first_write_s = t3 - t2
        rrd_mb = (out / "run.rrd").stat().st_size / 1e6
        acmi_mb = (out / "run.acmi").stat().st_size / 1e6
        if args.compare_log:
            log_s = per_frame_log(track, out / "log.rrd")
            col_s = columns_of_the_same(track, out / "col.rrd")

    med = statistics.median
    p_s, f_s, b_s, r_s, a_s = med(plain), med(flown), med(buffered), med(rrd), med(acmi)
    overhead = (f_s - p_s) + b_s + r_s

    def runs(xs):
        return ", ".join(f"{x:.3f}" for x in xs)

    print(f"plain flight:                  {p_s:7.3f} s  (runs: {runs(plain)})")
    print(f"flight with the recorder:      {f_s:7.3f} s  (runs: {runs(flown)})")
    print(f"recorder.track():              {b_s:7.3f} s")
    print(f"write_rrd ({rrd_mb:.1f} MB):           {r_s:7.3f} s  (runs: {runs(rrd)})")
    print(f"write_acmi ({acmi_mb:.1f} MB, optional): {a_s:7.3f} s  (runs: {runs(acmi)})")
    print(f"import rerun (once per process): {import_s:5.3f} s; first write_rrd"
          f" {first_write_s:.3f} s")
    print(f"overhead of recording (buffer + rrd): {overhead:.3f} s;"
          f" ratio recorded / plain: {(p_s + overhead) / p_s:.3f}x"
          f"  (with ACMI: {overhead + a_s:.3f} s, {(p_s + overhead + a_s) / p_s:.3f}x)")
    print(f"cold process (import rerun + overhead + ACMI): {import_s + overhead + a_s:.3f} s")
    if args.compare_log:
        print(f"transforms + plots, rr.log per frame: {log_s:.3f} s; send_columns:"
              f" {col_s:.3f} s; ratio {log_s / col_s:.0f}x")
    ok = overhead < MAX_OVERHEAD_S
    print(f"{'PASS' if ok else 'FAIL'}: recording adds {overhead:.3f} s to a"
          f" {args.duration:.0f} s engagement (bar: < {MAX_OVERHEAD_S:.0f} s)")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
