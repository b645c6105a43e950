"""Why did the ACC lose its lead? A frame-by-frame trace of one run: the lead selection, and
around a frame range the measurements near the ego lane with the tracks they fed.

    .venv/bin/python benchmarks/lead_trace.py SCENARIO POLICY SEED [--level extended+rails]
        [--frames 150-170] [--max-range 80] [--max-azimuth 0.2]

Printed first: every frame where the selected lead changes (track id, the true object it sits
on, the true lead, true and estimated gap, ego speed and acceleration) up to the first
collision. Then, for each frame of ``--frames``: every measurement with an azimuth within
+-``--max-azimuth`` (0.2 rad) and ``--max-range`` (range, azimuth, its lateral position
r sin(az), range rate, its residual against a stationary point's -u cos(az), apparent RCS,
the track ids it was assigned to, ``leader`` when it is the member of the track's cluster
that entered the update (the nearest), the track it started, ``split`` when it is one of a
split detection's two hypotheses, and the truth of its cell: the strongest source's kind,
the objects and the first one's true azimuth, the object / ghost / clutter power shares and
the overlap flags),
and every track near the ego lane (state x, y, vx, vy over ground in ego axes; status, hits,
misses, position standard deviations). Read by wrapping
:meth:`tracker.MultiTargetTracker.step` and :meth:`radar.sensor.RadarSensor.observe` (they
record and change nothing). The lead losses of ``docs/tracker.md`` were read with it
(outputs saved with the docs' commands).
"""

from __future__ import annotations

import argparse
import math


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario")
    ap.add_argument("policy")
    ap.add_argument("seed", type=int)
    ap.add_argument("--level", default="scenario",
                    help="'scenario' (as shipped) or a realism level, e.g. extended+rails")
    ap.add_argument("--frames", default="", help="FIRST-LAST: frames to show in detail")
    ap.add_argument("--max-range", type=float, default=80.0, help="[m]")
    ap.add_argument("--max-azimuth", type=float, default=0.2,
                    help="[rad] measurements shown within +- this azimuth")
    args = ap.parse_args()
    from harness.executors import single_blas_thread

    single_blas_thread()
    from dev_cases import case_run

    import harness.loop.perception as perception
    import tracker.multitarget as multitarget
    from harness.loop import run_episode

    first, _, last = args.frames.partition("-")
    shown = range(int(first), int(last or first) + 1) if first else range(0)
    scenario, spec = case_run(args.scenario, args.level, args.policy, args.seed)
    step, observe = multitarget.MultiTargetTracker.step, perception.RadarSensor.observe
    detail: list[str] = []
    counter = [0]
    truths: list = []

    def recording_observe(sensor, objects, **kwargs):
        frame = observe(sensor, objects, **kwargs)
        truths[:] = frame.truths
        return frame

    def truth_of(m) -> str:
        if m.detection_id is None or m.detection_id >= len(truths):
            return ""
        t = truths[m.detection_id]
        flags = [name for name, on in (("overlap", t.overlap), ("self-ghost", t.self_ghost_overlap),
                                       ("clutter-overlap", t.clutter_overlap)) if on]
        true_az = (f" at {math.degrees(t.azimuths_rad[0]):.2f} deg" if t.azimuths_rad else "")
        return (f"  truth {t.source} {list(t.object_ids)}{true_az} shares obj/ghost/clutter "
                f"{t.object_share:.2f}/{t.ghost_share:.2f}/{t.clutter_share:.2f} "
                + " ".join(flags))

    def tracing_step(self, measurements, time_s, ego_motion):
        result = step(self, measurements, time_s, ego_motion)
        frame = counter[0]
        counter[0] += 1
        if frame not in shown:
            return result
        u = ego_motion.speed_mps
        detail.append(f"-- frame {frame} t={time_s:.2f} s u={u:.2f} m/s, "
                      f"{len(measurements)} measurements")
        hypotheses: dict[int, int] = {}
        for m in measurements:
            hypotheses[m.detection_id] = hypotheses.get(m.detection_id, 0) + 1
        assigned: dict[int, list[int]] = {}
        for track_id, index in result.assignments:
            assigned.setdefault(index, []).append(track_id)
        # with partitioning an assignment lists every member of the track's cluster; only
        # the leader (the member nearest in range, tracker.partition) enters the update
        members: dict[int, list[int]] = {}
        for track_id, index in result.assignments:
            members.setdefault(track_id, []).append(index)
        leaders = {min(idx, key=lambda i: measurements[i].range_m) for idx in members.values()}
        born = {index: track_id for track_id, index in result.births}
        for i, m in enumerate(measurements):
            if (m.azimuth_rad is None or m.range_m > args.max_range
                    or abs(m.azimuth_rad) > args.max_azimuth):
                continue
            residual = m.range_rate_mps + u * math.cos(m.azimuth_rad)
            rcs = "-" if m.rcs_dbsm is None else f"{m.rcs_dbsm:6.1f}"
            split = " split" if hypotheses[m.detection_id] > 1 else ""
            detail.append(f"   m{i:<3d}{split} r={m.range_m:6.2f} "
                          f"az={math.degrees(m.azimuth_rad):6.2f} "
                          f"y={m.range_m * math.sin(m.azimuth_rad):6.2f} "
                          f"rr={m.range_rate_mps:7.2f} stationary residual={residual:6.2f} "
                          f"rcs={rcs} -> {assigned.get(i, '-')}"
                          f"{' leader' if i in leaders else ''}"
                          f"{f' births T{born[i]}' if i in born else ''}{truth_of(m)}")
        for tk in result.tracks:
            x, y, vx, vy = (float(v) for v in tk.state)
            if abs(y) < 4.0 and 0.0 < x < args.max_range:
                detail.append(f"   T{tk.id:<4d} {tk.status.name:10s} x={x:6.1f} y={y:6.2f} "
                              f"vx={vx:6.2f} vy={vy:6.2f} hits={tk.hits} misses={tk.misses} "
                              f"sx={math.sqrt(tk.covariance[0, 0]):.2f} "
                              f"sy={math.sqrt(tk.covariance[1, 1]):.2f}")
        return result

    multitarget.MultiTargetTracker.step = tracing_step
    perception.RadarSensor.observe = recording_observe
    try:
        log = run_episode(scenario, spec)
    finally:
        multitarget.MultiTargetTracker.step = step
        perception.RadarSensor.observe = observe
    previous = None
    for f in log.frames:
        state = (f.selected_lead_truth == f.true_lead, f.selected_lead, f.true_lead)
        if state != previous or f.collisions:
            print(f"{f.frame:4d} t={f.time_s:6.2f} s ego {f.ego_speed_mps:5.2f} m/s "
                  f"{f.ego_accel_mps2:6.2f} m/s^2  lead track {f.selected_lead} on "
                  f"{f.selected_lead_truth}, true lead {f.true_lead}: gap {f.true_gap_m:6.1f} m "
                  f"(estimated {f.est_gap_m:6.1f}), lead speed {f.true_lead_speed_mps:5.2f} m/s"
                  + (f", COLLISION with {f.collisions}" if f.collisions else ""))
        previous = state
        if f.collisions:
            break
    print("\n".join(detail))


if __name__ == "__main__":
    main()
