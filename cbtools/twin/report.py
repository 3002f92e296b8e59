"""`twin analyze` on a loaded run, and the paper's tables (4.1-4.4) as text."""
from __future__ import annotations

import numpy as np

from cbtools.twin import constants as C
from cbtools.twin.analysis import analyze_streams, latency_stats, message_counts, per_run_stats, pose_reached_ns
from cbtools.twin.kinematics import chain


def _fk_for(names: tuple[str, ...], robot: str):
    ch = chain(robot)
    idx = [C.FRAME_JOINTS.index(n) for n in names]

    def fk(q: np.ndarray) -> np.ndarray:
        full = np.tile(ch.home, (len(q), 1))
        full[:, idx] = q
        return ch.ee_position(full)

    return fk


def _robot(run) -> str:
    r = run.params.get("robot")
    if r in C.ROBOTS:
        return r
    return "kr120" if "E1" in run.virtual.names else "kr5"


def _messages(run) -> dict:
    s = run.stats or {}
    cmd_rx = run.latency.get(C.DIR_COMMAND, np.zeros((0, 3)))
    out = {}
    sent = s.get("commands_sent", run.command_count or None)   # None: inferred from the seq range
    if len(cmd_rx) or s.get("commands_received", -1) >= 0:
        out["command"] = message_counts(cmd_rx[:, 0], sent=sent, malformed=s.get("malformed_command", 0))
        out["command"]["refused"] = int(s.get("refused_command", 0))
    else:                                            # a real PLC: only its acknowledgements are known
        acks = run.latency.get(C.DIR_ROUNDTRIP, np.zeros((0, 3)))[:, 0]
        out["command"] = {"sent": int(sent or 0), "received": None, "lost": None, "duplicated": None,
                          "out_of_order": None, "malformed": None, "acknowledged": int(len(np.unique(acks)))}
    st_rx = run.latency.get(C.DIR_STATE, np.zeros((0, 3)))
    sampled = bool(s.get("state_sampled", False))
    st_sent = s.get("states_sent", -1)
    st = message_counts(st_rx[:, 0], sent=None if (sampled or st_sent < 0) else st_sent,
                        malformed=s.get("malformed_state", 0))
    if sampled:                                      # a polled variable: unseen states were overwritten
        st["overwritten"] = max(0, int(st_sent) - int(np.unique(st_rx[:, 0]).size)) if st_sent >= 0 else None
        st["sent"] = int(st_sent) if st_sent >= 0 else st["sent"]
        st["lost"] = 0
    out["state"] = st
    for k in ("sent", "received", "lost", "duplicated", "out_of_order", "malformed"):
        vals = [d.get(k) for d in (out["command"], out["state"]) if d.get(k) is not None]
        out[k] = int(sum(vals))
    out["reconnects"] = int(s.get("reconnects_virtual", 0)) + int(s.get("reconnects_physical", 0))
    out["pca_triggers"] = int(s.get("pca_triggers", 0))
    return out


def _run_groups(run, seqs: np.ndarray) -> list[np.ndarray]:
    """Masks over ``seqs`` (command sequence numbers), one per complete trajectory run of the
    log (/twin/runs); every run when none is complete; the whole log as one run without it."""
    runs = run.runs or []
    use = [r for r in runs if r.get("complete")] or runs
    if not use:
        return [np.ones(len(seqs), bool)]
    return [(seqs >= r["first_seq"]) & (seqs <= r["last_seq"]) for r in use]


def transmission(run, reach_tol: float = 1e-3) -> dict | None:
    """Table 4.1 for one log: per-frame transmission times grouped by trajectory run.

    VtoV (peer virtual): the one-way command time, sent -> received by the second virtual
    robot. VtoP: sent -> the first physical state that reports the commanded pose reached
    (``analysis.pose_reached_ns``), the seed's "stopped when receiving the corresponding pose"."""
    peer = run.params.get("peer", "physical")
    if peer == "virtual":
        rows = run.latency.get(C.DIR_COMMAND, np.zeros((0, 3), np.int64))
        if not len(rows):
            return None
        ms = (rows[:, 2] - rows[:, 1]) * 1e-6
        groups = _run_groups(run, rows[:, 0])
        out = per_run_stats([ms[g] for g in groups])
        out.update(definition="one-way: command sent -> received by the second virtual robot", unreached=0)
        return out
    if run.command is None:
        return None
    names = run.command.names
    pi = [run.physical.names.index(n) for n in names if n in run.physical.names]
    ci = [i for i, n in enumerate(names) if n in run.physical.names]
    tol = np.array([reach_tol] * len(ci))
    reached = pose_reached_ns(run.command.t_ns, run.command.q[:, ci], run.physical.t_ns, run.physical.q[:, pi], tol)
    seqs = np.arange(len(run.command.t_ns), dtype=np.int64)
    ok = reached >= 0
    ms = (reached - run.command.t_ns) * 1e-6
    groups = _run_groups(run, seqs)
    out = per_run_stats([ms[g & ok] for g in groups])
    out.update(definition=f"command sent -> physical state reporting the commanded pose reached "
                          f"(every joint within {reach_tol:g} rad / m)",
               unreached=int(sum(int((g & ~ok).sum()) for g in groups)))
    return out


def analyze_run(run, *, lag_compensation: bool = False, max_lag_s: float = 1.0, reach_tol: float = 1e-3) -> dict:
    """The JSON object of `twin analyze --json`."""
    physical = run.measured if run.measured is not None else run.physical
    a = analyze_streams(run.virtual, physical, lag_compensation=lag_compensation, max_lag_s=max_lag_s,
                        fk=_fk_for(tuple(n for n in run.virtual.names if n in physical.names), _robot(run)))
    out = a.to_json()
    out["physical_source"] = (f"{C.TOPIC_MEASURED} (the robot's record, every PLC cycle)"
                              if run.measured is not None else f"{C.TOPIC_PHYSICAL} (states received by the bridge)")
    out["latency_ms"] = {d: latency_stats(v[:, 1], v[:, 2]) for d, v in run.latency.items() if len(v)}
    out["transmission_ms"] = transmission(run, reach_tol)
    out["messages"] = _messages(run)
    if run.params.get("fault", "none") not in (None, "none"):       # every frame it lost was the fault's
        out["messages"]["fault_dropped"] = out["messages"]["command"].get("lost") or 0
    out["pca"] = _pca_summary(run)
    out["pca"]["peak_joint_speed"] = _peak_speed(physical)
    out["run"] = {k: run.params.get(k) for k in ("transport", "peer", "trajectory", "robot", "rate", "qos", "codec",
                                                  "joint_resolution", "repeat", "pca", "fault", "fault_start_s",
                                                  "fault_duration_s", "pca_threshold")
                  if k in run.params}
    return out


def _peak_speed(s, window_s: float = 0.01) -> float:
    """Largest A1..A6 speed of a joint stream over ``window_s`` windows, rad/s: how hard the robot
    moved (a robot that catches up after lost frames jumps)."""
    t = (s.t_ns - s.t_ns[0]) * 1e-9
    cols = [i for i, n in enumerate(s.names) if n != "E1"]
    if len(t) < 2 or not cols:
        return 0.0
    j = np.searchsorted(t, t + window_s)
    ok = j < len(t)
    if not ok.any():
        return 0.0
    i = np.flatnonzero(ok)
    dq = np.abs(np.asarray(s.q)[j[ok]][:, cols] - np.asarray(s.q)[i][:, cols])
    return float(np.max(dq / (t[j[ok]] - t[i])[:, None]))


def _pca_summary(run) -> dict:
    ev = run.pca_events or []
    holds = [e["duration_ns"] for e in ev if e["event"] == C.EV_REPLAN]
    trig = [e for e in ev if e["event"] == C.EV_TRIGGER]
    return {"triggers": int((run.stats or {}).get("pca_triggers", len(trig))), "replans": len(holds),
            "held_s": float(sum(holds) * 1e-9), "max_diff": float(max((e["diff"] for e in trig), default=0.0)),
            "silences": sum(1 for e in ev if e["event"] == C.EV_SILENCE)}


def _f(v, spec=".5f") -> str:
    if v is None:
        return "-"
    if abs(v) < 1e-3 and v != 0:
        return f"{v:.3e}"
    return format(v, spec)


def _resolution(res: dict) -> str:
    r = res.get("run", {})
    if r.get("transport") == "mqtt" and r.get("codec", "fixed") == "fixed":
        return f"Fig 4.8 frame, joint resolution {r.get('joint_resolution', '0.001deg').replace('0.001', '0.001 ')}"
    return "float64 frame (lossless)"


def _joint_table(joints: dict, ee: dict | None, lag_ms: float, title: str) -> list[str]:
    lines = [title, f"{'Joint':8s}{'Average Error':>16s}{'Maximum Error':>16s}{'lag ms':>10s}"]
    for n, e in joints.items():
        unit = "m" if n == "E1" else "rad"
        lines.append(f"{n + ' (' + unit + ')':8s}{_f(e['avg']):>16s}{_f(e['max']):>16s}{lag_ms:>10.2f}")
    if ee:
        lines.append("")
        lines.append(f"{'EE (mm)':8s}{'Average Error':>16s}{'Maximum Error':>16s}{'lag ms':>10s}")
        for k, e in ee.items():
            lines.append(f"{k.upper() if k != 'overall' else 'Overall':8s}{e['avg']:>16.3f}{e['max']:>16.3f}"
                         f"{lag_ms:>10.2f}")
    return lines


def render_single(res: dict) -> str:
    """One run's analysis in the layout of the paper's tables: the seed's definition first,
    the lag-compensated variant (if asked) as a labelled second table."""
    lines = [f"samples virtual {res['samples']['virtual']}, physical {res['samples']['physical']} "
             f"({res.get('physical_source', C.TOPIC_PHYSICAL)}); {_resolution(res)}", ""]
    lines += _joint_table(res["joints"], res.get("ee_mm"), res["lag_ms"],
                          "Errors, seed's definition: aligned to the same number of samples, estimated lag not removed")
    comp = res.get("compensated")
    if comp:
        lines.append("")
        lines += _joint_table(comp["joints"], comp.get("ee_mm"), comp["lag_ms"],
                              "Variant (not the seed's): errors after removing the estimated lag")
    tm = res.get("transmission_ms")
    if tm and tm["runs"]:
        lines.append("")
        lines.append(f"transmission (ms, Table 4.1): {tm['definition']}")
        lines.append(f"{'':4s}{'runs':>6s}{'avg':>9s}{'max':>9s}{'min':>9s}   per frame:{'n':>8s}{'p50':>9s}"
                     f"{'p99':>9s}{'max':>9s}")
        lines.append(f"{'':4s}{tm['runs']:>6d}{tm['avg']:>9.3f}{tm['max']:>9.3f}{tm['min']:>9.3f}   {'':10s}"
                     f"{tm['frames']:>8d}{tm['frame_p50']:>9.3f}{tm['frame_p99']:>9.3f}{tm['frame_max']:>9.3f}"
                     + (f"   ({tm['unreached']} frames never reported reached)" if tm.get("unreached") else ""))
    lines.append("")
    lines.append(f"{'latency (ms)':14s}{'count':>8s}{'min':>9s}{'avg':>9s}{'p50':>9s}{'p99':>9s}{'max':>9s}")
    for d, s in res["latency_ms"].items():
        lines.append(f"{d:14s}{s['count']:>8d}" + "".join(f"{s[k]:>9.3f}" for k in ("min", "avg", "p50", "p99", "max")))
    m = res["messages"]
    lines.append("")
    lines.append("messages   " + "  ".join(f"{k} {m[k]}" for k in ("sent", "received", "lost", "duplicated",
                                                                    "out_of_order", "malformed")))
    for d in ("command", "state"):
        lines.append(f"  {d:8s} " + "  ".join(f"{k} {v}" for k, v in m[d].items()))
    lines.append(f"  reconnects {m['reconnects']}  pca_triggers {m['pca_triggers']}"
                 + (f"  fault_dropped {m['fault_dropped']}" if m.get("fault_dropped") else ""))
    return "\n".join(lines)


def _is_fault(r: dict) -> bool:
    return r["run"].get("fault", "none") not in (None, "none") or r["run"].get("pca") is False


def render_tables(results: list[dict], lag_compensation: bool = False) -> str:
    """Tables 4.1-4.4 from many runs by the seed's definitions, labelled by each run's
    transport / peer / trajectory; the lag-compensated variants (if asked) and the
    fault-injected PCA runs as labelled extra tables."""
    plain = [r for r in results if not _is_fault(r)]

    def pick(transport, peer, trajectories):
        return [r for r in plain if r["run"].get("transport") == transport and r["run"].get("peer") == peer
                and r["run"].get("trajectory") in trajectories]

    cart = ("x", "y", "z", "triangle", "cartesian")
    out = ["Table 4.1 Data transmission time between two robots (ms)",
           "(one value per trajectory run, the mean of its frames; average / maximum / minimum over runs; "
           "frame columns: over all frames, extra)",
           f"{'':14s}{'Average Time':>14s}{'Maximum Time':>14s}{'Minimum Time':>14s}{'runs':>6s}"
           f"{'frame p50':>11s}{'frame p99':>11s}{'frame max':>11s}{'frames':>8s}"]
    for tr in ("mqtt", "ads"):
        for peer, label in (("virtual", "VtoV"), ("physical", "VtoP")):
            rows = pick(tr, peer, cart)
            s = rows[0].get("transmission_ms") if rows else None
            if s and s["runs"]:
                out.append(f"{tr.upper() + ' (' + label + ')':14s}{s['avg']:>14.3f}{s['max']:>14.3f}"
                           f"{s['min']:>14.3f}{s['runs']:>6d}{s['frame_p50']:>11.3f}{s['frame_p99']:>11.3f}"
                           f"{s['frame_max']:>11.3f}{s['frames']:>8d}"
                           + (f"  ({s['unreached']} unreached)" if s.get("unreached") else ""))
    out.append("VtoV: command sent -> received by a second virtual robot; VtoP: command sent -> the physical "
               "robot's state reporting the commanded pose reached")
    specs = (("Table 4.2 Joint angle errors, planned reaching trajectory (rad)", ("reach",), C.FRAME_JOINTS[:6],
              "joints"),
             ("Table 4.3 Joint errors, joint control mode, random goals (rad; E1 m)", ("random",), C.FRAME_JOINTS,
              "joints"),
             ("Table 4.4 End-effector errors, Cartesian path mode (mm)", cart, ("x", "y", "z", "overall"), "ee_mm"))
    variants = [(None, "")]
    if lag_compensation:
        variants.append(("compensated", " -- variant (not the seed's): estimated lag removed"))
    for which, suffix in variants:
        for title, trajs, joints, key in specs:
            cols = [(tr, pick(tr, "physical", trajs)) for tr in ("mqtt", "ads")]
            cols = [(tr, rows[0]) for tr, rows in cols if rows]
            cols = [(tr, r if which is None else r.get(which)) for tr, r in cols]
            cols = [(tr, r) for tr, r in cols if r]
            if not cols:
                continue
            res_note = "; ".join(f"{tr.upper()}: {_resolution(r0)}" for tr, r0 in
                                 ((tr, rows[0]) for tr, rows in ((t, pick(t, "physical", trajs)) for t, _ in cols)))
            aligned = ("aligned to the same number of samples, estimated lag not removed" if which is None
                       else "virtual shifted by the estimated lag, on the physical timestamps")
            out += ["", title + suffix,
                    f"({aligned}; {res_note})",
                    f"{'':10s}" + "".join(f"{tr.upper() + ' avg':>14s}{tr.upper() + ' max':>14s}"
                                          f"{tr.upper() + ' lag ms':>14s}"
                                          for tr, _ in cols)]
            for j in joints:
                cells = []
                for _, r in cols:
                    e = (r.get(key) or {}).get(j)
                    if key == "joints":
                        cells += [_f(e["avg"]) if e else "-", _f(e["max"]) if e else "-"]
                    else:
                        cells += [f"{e['avg']:.3f}" if e else "-", f"{e['max']:.3f}" if e else "-"]
                    cells.append(f"{r['lag_ms']:.1f}")
                label = j.upper() if key == "ee_mm" and j != "overall" else ("Overall" if j == "overall" else j)
                out.append(f"{label:10s}" + "".join(f"{c:>14s}" for c in cells))
    faults = [r for r in results if _is_fault(r)]
    if faults:
        out += ["", "Algorithm 5 (PCA) under an injected fault (not in the seed)",
                "(the physical robot loses every command frame for a while; errors by the seed's definition, rad)",
                f"{'':24s}{'PCA':>5s}{'dropped':>9s}{'triggers':>10s}{'replans':>9s}{'held s':>8s}"
                f"{'avg err':>11s}{'max err':>11s}{'max joint':>10s}{'peak rad/s':>12s}"]
        for r in faults:
            run = r["run"]
            jmax = max(r["joints"], key=lambda n: r["joints"][n]["max"])
            avg = max(e["avg"] for e in r["joints"].values())
            label = f"{run.get('transport', '?').upper()} {run.get('trajectory', '?')} {run.get('fault', 'none')}"
            p = r.get("pca") or {}
            out.append(f"{label:24s}{'on' if run.get('pca', True) else 'off':>5s}"
                       f"{r['messages'].get('fault_dropped', 0):>9d}{p.get('triggers', 0):>10d}"
                       f"{p.get('replans', 0):>9d}{p.get('held_s', 0.0):>8.2f}{_f(avg):>11s}"
                       f"{_f(r['joints'][jmax]['max']):>11s}{jmax:>10s}{p.get('peak_joint_speed', 0.0):>12.2f}")
        out.append("avg err: the largest per-joint average error; max err: the largest error of any joint "
                   f"(threshold {faults[0]['run'].get('pca_threshold', 0.1)} rad); peak: the robot's fastest "
                   "joint over 10 ms")
    return "\n".join(out)
