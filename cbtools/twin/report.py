"""`twin analyze` on a loaded run, and the paper's tables (4.1-4.4) as text."""
from __future__ import annotations

import numpy as np

from cbtools.twin import constants as C
from cbtools.twin.analysis import analyze_streams, latency_stats, message_counts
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


def analyze_run(run, *, lag_compensation: bool = True, max_lag_s: float = 1.0) -> dict:
    """The JSON object of `twin analyze --json`."""
    a = analyze_streams(run.virtual, run.physical, lag_compensation=lag_compensation, max_lag_s=max_lag_s,
                        fk=_fk_for(tuple(n for n in run.virtual.names if n in run.physical.names), _robot(run)))
    out = a.to_json()
    out["latency_ms"] = {d: latency_stats(v[:, 1], v[:, 2]) for d, v in run.latency.items() if len(v)}
    out["messages"] = _messages(run)
    out["run"] = {k: run.params.get(k) for k in ("transport", "peer", "trajectory", "robot", "rate", "qos", "codec")
                  if k in run.params}
    return out


def _f(v, spec=".5f") -> str:
    if v is None:
        return "-"
    if abs(v) < 1e-3 and v != 0:
        return f"{v:.3e}"
    return format(v, spec)


def render_single(res: dict) -> str:
    """One run's analysis in the layout of the paper's tables."""
    lines = [f"lag: {res['lag_ms']:.2f} ms ({'removed' if res['lag_compensated'] else 'not removed'}); "
             f"samples virtual {res['samples']['virtual']}, physical {res['samples']['physical']}"]
    lines.append("")
    lines.append(f"{'Joint':8s}{'Average Error':>16s}{'Maximum Error':>16s}")
    for n, e in res["joints"].items():
        unit = "m" if n == "E1" else "rad"
        lines.append(f"{n + ' (' + unit + ')':8s}{_f(e['avg']):>16s}{_f(e['max']):>16s}")
    if res.get("ee_mm"):
        lines.append("")
        lines.append(f"{'EE (mm)':8s}{'Average Error':>16s}{'Maximum Error':>16s}")
        for k, e in res["ee_mm"].items():
            lines.append(f"{k.upper() if k != 'overall' else 'Overall':8s}{e['avg']:>16.3f}{e['max']:>16.3f}")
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
    lines.append(f"  reconnects {m['reconnects']}  pca_triggers {m['pca_triggers']}")
    return "\n".join(lines)


def render_tables(results: list[dict]) -> str:
    """Tables 4.1-4.4 from many runs, labelled by each run's transport / peer / trajectory."""
    def pick(transport, peer, trajectories):
        return [r for r in results if r["run"].get("transport") == transport and r["run"].get("peer") == peer
                and r["run"].get("trajectory") in trajectories]

    cart = ("x", "y", "z", "triangle", "cartesian")
    out = ["Table 4.1 Data transmission time between two robots (ms)",
           f"{'':14s}{'Average Time':>14s}{'Maximum Time':>14s}{'Minimum Time':>14s}{'p99':>10s}{'n':>8s}"]
    for tr in ("mqtt", "ads"):
        for peer, label, direction in (("virtual", "VtoV", C.DIR_COMMAND), ("physical", "VtoP", C.DIR_ROUNDTRIP)):
            rows = pick(tr, peer, cart)
            if not rows:
                continue
            s = rows[0]["latency_ms"].get(direction)
            if s and s["count"]:
                out.append(f"{tr.upper() + ' (' + label + ')':14s}{s['avg']:>14.3f}{s['max']:>14.3f}"
                           f"{s['min']:>14.3f}{s['p99']:>10.3f}{s['count']:>8d}")
    out.append("VtoV: one-way command time to a second virtual robot; VtoP: command sent -> physical state acknowledging it")
    for title, trajs, joints, key in (
            ("Table 4.2 Joint angle errors, planned reaching trajectory (rad)", ("reach",), C.FRAME_JOINTS[:6], "joints"),
            ("Table 4.3 Joint errors, joint control mode, random goals (rad; E1 m)", ("random",), C.FRAME_JOINTS, "joints"),
            ("Table 4.4 End-effector errors, Cartesian path mode (mm)", cart, ("x", "y", "z", "overall"), "ee_mm")):
        cols = [(tr, pick(tr, "physical", trajs)) for tr in ("mqtt", "ads")]
        cols = [(tr, rows[0]) for tr, rows in cols if rows]
        if not cols:
            continue
        out += ["", title, f"{'':10s}" + "".join(f"{tr.upper() + ' avg':>14s}{tr.upper() + ' max':>14s}" for tr, _ in cols)]
        for j in joints:
            cells = []
            for _, r in cols:
                e = (r.get(key) or {}).get(j)
                cells += [_f(e["avg"]) if e else "-", _f(e["max"]) if e else "-"] if key == "joints" else \
                         [f"{e['avg']:.3f}" if e else "-", f"{e['max']:.3f}" if e else "-"]
            label = j.upper() if key == "ee_mm" and j != "overall" else ("Overall" if j == "overall" else j)
            out.append(f"{label:10s}" + "".join(f"{c:>14s}" for c in cells))
        lags = ", ".join(f"{tr.upper()} lag {r['lag_ms']:.1f} ms" for tr, r in cols)
        out.append(f"(errors after removing the estimated lag: {lags})")
    return "\n".join(out)
