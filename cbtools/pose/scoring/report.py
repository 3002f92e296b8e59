"""score-pose's printed tables: the result (cbtools.pose.scoring.score) in the seed's layout."""

from __future__ import annotations

import re

from cbtools.pose import constants as C
from cbtools.pose import metrics
from cbtools.pose.scoring.score import SCORED

ROW = {"cabin": "Boom", "boom_stick": "Boom Stick", "stick_bucket": "Stick Bucket",
       "bucket_tip": "Bucket"}
"""The seed's row names of each keypoint (Tables 2.3 and 2.5)."""


def _v(x, fmt: str = "{:.2f}") -> str:
    return "--" if x is None else fmt.format(x)


def _table(title: str, head: list[str], rows: list[list[str]]) -> str:
    cols = [head] + rows
    width = [max(len(r[i]) for r in cols) for i in range(len(head))]
    def line(r):
        return "  ".join(c.ljust(width[0]) if i == 0 else c.rjust(width[i])
                                   for i, c in enumerate(r))
    return "\n".join([title, line(head), *map(line, rows)])


def _angle(mode: str) -> str:
    m = re.fullmatch(r"drone(\d+)", mode)
    return f"{m.group(1)}°" if m else (mode or "?")


def render(res: dict) -> str:
    """The tables in the seed's layout (one column per estimate)."""
    est = res["estimates"]
    out = [f"score-pose: truth {res['truth']} ({res['machine'] or 'machine ?'}), split "
           f"{res['split']}: {res['frames_scored']} of {res['frames']} frames; estimates: "
           + ", ".join(f"{k} = {v['topic']} of {v['log']}" for k, v in est.items())]
    t23 = res["table_2_3"]
    if t23:
        head = ["(mm)"] + [f"{k} mm" for k in t23] + [f"{k} px" for k in t23]
        rows = [[ROW[kp]] + [_v(r["mm"][kp]) for r in t23.values()] +
                [_v(r["px"][kp]) for r in t23.values()] for kp in C.KEYPOINTS]
        rows.append(["Mean"] + [_v(r["mm_all"]) for r in t23.values()] +
                    [_v(r["px_all"]) for r in t23.values()])
        out.append(_table("Table 2.3 Average Euclidean distance between the predicted and the "
                          "ground truth joint location (2D)", head, rows))
        rows = [[ROW[kp]] + [_v(r["pck"][kp], "{:.1f}") for r in t23.values()] for kp in C.KEYPOINTS]
        rows.append(["All"] + [_v(r["pck_all"], "{:.1f}") for r in t23.values()])
        out.append(_table(f"PCKb@{res['alpha']:g} (%)", ["(%)"] + list(t23), rows))
    for key, what in (("table_2_4", "2D, px"), ("table_2_4_3d", "3D, m; beyond the seed")):
        t = res[key]
        if t:
            rows = [[c.capitalize()] + [_v(r[c], "{:.1f}") for r in t.values()] for c in metrics.COMPONENTS]
            out.append(_table(f"Table 2.4 Error percentage of the predicted component length ({what})",
                              ["(%)"] + list(t), rows))
    t25 = res["table_2_5"]
    if t25:
        names = {"vision": "3D Vision-based", "imu": "Sensor-based"}
        rows = [[ROW["cabin"]] + ["--"] * len(t25)]
        rows += [[ROW[kp]] + [_v(r["mm"][kp]) for r in t25.values()] for kp in SCORED]
        rows.append(["Mean"] + [_v(r["mm_all"]) for r in t25.values()])
        out.append(_table("Table 2.5 Average Euclidean distance between the predicted and the "
                          "ground truth joint location (3D, cabin-aligned)",
                          ["(mm)"] + [names.get(k, k) for k in t25], rows))
    for label, groups in res["table_2_6"].items():
        rows = [[_angle(g), _v(v["x"], "{:.1f}"), _v(v["y"], "{:.1f}"), _v(v["z"], "{:.1f}"), str(v["n"])]
                for g, v in sorted(groups.items())]
        out.append(_table(f"Table 2.6 Average bucket pose error by view ({label}; world X, Y, Z)",
                          ["View Angle", "X (mm)", "Y (mm)", "Z (mm)", "n"], rows))
    proto = res.get("protocol")
    if proto:
        methods = proto["methods"]
        head = ["Point"] + [f"{k} {ax.upper()}" for k in methods for ax in "xyz"]
        rows = [[str(p)] + [_v(m[ax][i], "{:.1f}") for m in methods.values() for ax in "xyz"]
                for i, p in enumerate(proto["points"])]
        rows.append(["Mean"] + [_v(m["mean"][ax], "{:.1f}") for m in methods.values() for ax in "xyz"])
        rows.append(["Cumulative"] + [_v(m["cumulative"][ax][-1], "{:.1f}")
                                      for m in methods.values() for ax in "xyz"])
        out.append(_table(f"Fig 2.21/2.22/2.25 Bucket error per protocol point (mm, mean of "
                          f"{proto['repeats']} repeats)", head, rows))
        out.append("Bucket mean of X/Y/Z (mm): " + ", ".join(
            f"{k} {_v(m['mean']['xyz'], '{:.1f}')}" for k, m in methods.items()))
    return "\n\n".join(out)
