"""Generic stages over any log: `filter` (topics and time range) and `merge`."""

from __future__ import annotations

from dataclasses import dataclass, field

from cbtools.errors import BadInput
from cbtools.log.reader import LogReader
from cbtools.stage import StageContext, stage


@dataclass(frozen=True)
class FilterConfig:
    include: list[str] = field(default_factory=list)
    """Regexes (anchored at both ends) of topics to keep; empty keeps all."""
    exclude: list[str] = field(default_factory=list)
    """Regexes (anchored at both ends) of topics to drop."""
    start_ns: int | None = None
    """First log_time kept (ns, inclusive)."""
    end_ns: int | None = None
    """Last log_time kept (ns, inclusive)."""

    def __post_init__(self):
        if self.start_ns is not None and self.end_ns is not None and self.end_ns < self.start_ns:
            raise BadInput(f"end_ns {self.end_ns} is before start_ns {self.start_ns}")


def copy_messages(reader: LogReader, writer, topics: list[str], start_ns=None, end_ns=None) -> int:
    """Copy the CDR bytes of `topics` unchanged (no decode/encode round trip)."""
    ids: dict[int, int] = {}
    n = 0
    for channel, message in reader.raw_messages(topics, start_ns, end_ns):
        out = ids.get(channel.id)
        if out is None:
            out = ids[channel.id] = writer.raw_channel(channel.topic,
                                                       *reader.definition(channel.id))
        writer.write_raw(out, message.data, message.log_time, message.publish_time)
        n += 1
    return n


@stage("filter", config=FilterConfig)
def filter_stage(ctx: StageContext, cfg: FilterConfig) -> dict:
    from cbtools.cli_util import select_topics

    if len(ctx.inputs) != 1:
        raise BadInput(f"filter takes one input log, got {len(ctx.inputs)}")
    with LogReader(ctx.inputs[0]) as reader:
        topics = select_topics(reader.topics(), cfg.include, cfg.exclude)
        if not topics:
            raise BadInput(f"{ctx.inputs[0]}: no topic matches --include/--exclude; "
                           f"it has: {', '.join(reader.topics())}")
        with ctx.writer() as w:
            n = copy_messages(reader, w, topics, cfg.start_ns, cfg.end_ns)
            for a in reader.attachments():
                w.attach(a.name, a.data, a.media_type, a.log_time_ns)
    return {"topics": len(topics), "messages": n}


@dataclass(frozen=True)
class MergeConfig:
    pass


@stage("merge", config=MergeConfig)
def merge_stage(ctx: StageContext, cfg: MergeConfig) -> dict:
    """All messages of all inputs in one log; a topic in two inputs must have one type."""
    readers = [LogReader(p) for p in ctx.inputs]
    try:
        seen: dict[str, tuple[str, str]] = {}
        for r in readers:
            for c in r.channels():
                if c.topic in seen and seen[c.topic][0] != c.schema:
                    raise BadInput(f"{r.path}: topic '{c.topic}' carries {c.schema}, but "
                                   f"{seen[c.topic][1]} has it as {seen[c.topic][0]}")
                seen.setdefault(c.topic, (c.schema, str(r.path)))
        n = 0
        with ctx.writer() as w:
            for r in readers:
                n += copy_messages(r, w, r.topics())
                for a in r.attachments():
                    w.attach(a.name, a.data, a.media_type, a.log_time_ns)
    finally:
        for r in readers:
            r.close()
    return {"inputs": len(readers), "messages": n}
