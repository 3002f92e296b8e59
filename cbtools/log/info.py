"""`cbtools info`: what a log holds and how it was made."""

from __future__ import annotations

from pathlib import Path

from cbtools.log.reader import LogReader


def describe(path: Path) -> dict:
    """Channels, counts, time span, attachments, metadata names and provenance as one dict."""
    with LogReader(path) as r:
        start, end = r.time_span()
        return {
            "path": str(path),
            "channels": [{"topic": c.topic, "type": c.schema, "count": c.count}
                         for c in r.channels()],
            "message_count": sum(c.count for c in r.channels()),
            "start_ns": start,
            "end_ns": end,
            "duration_s": None if start is None else (end - start) / 1e9,
            "attachments": [{"name": a.name, "media_type": a.media_type, "bytes": len(a.data)}
                            for a in r.attachments()],
            "metadata": sorted(r.metadata()),
            "provenance": r.provenance(),
        }


def render(summary: dict) -> None:
    import json

    from rich.console import Console
    from rich.table import Table

    console = Console()
    span = ("empty" if summary["start_ns"] is None else
            f"{summary['start_ns']} .. {summary['end_ns']} ns ({summary['duration_s']:.3f} s)")
    console.print(f"[bold]{summary['path']}[/]  {summary['message_count']} messages, {span}")
    table = Table("topic", "type", "messages")
    for c in summary["channels"]:
        table.add_row(c["topic"], c["type"], str(c["count"]))
    console.print(table)
    if summary["attachments"]:
        att = Table("attachment", "media type", "bytes")
        for a in summary["attachments"]:
            att.add_row(a["name"], a["media_type"], str(a["bytes"]))
        console.print(att)
    prov = summary["provenance"]
    if prov is None:
        console.print("provenance: none (not written by a cbtools stage)")
        return
    console.print(f"[bold]provenance[/]: stage [cyan]{prov.get('stage')}[/] "
                  f"(cbtools {prov.get('cbtools_version')}), seed {prov.get('seed') or '-'}, "
                  f"{prov.get('start_time')} .. {prov.get('end_time')}")
    console.print("  params: " + json.dumps(prov.get("params"), sort_keys=True), soft_wrap=True)
    for inp in prov.get("inputs") or []:
        console.print(f"  input: {inp['path']}  sha256 {inp['sha256'][:16]}…")
