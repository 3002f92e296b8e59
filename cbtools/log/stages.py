"""Generic stages over any log: `filter` (topics and time range) and `merge`."""

from __future__ import annotations

from dataclasses import dataclass, field

from cbtools.errors import BadInput
from cbtools.log.msgdef import quote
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


def check_definitions(readers: list[LogReader], topics: list[list[str]] | None = None) -> None:
    """BadInput unless every schema the copies would write is valid, and every schema name
    has one layout across all inputs (the output holds one definition per name, so a second
    layout would make its messages undecodable) and every topic one type."""
    by_name: dict[str, tuple[tuple, str, str]] = {}
    by_topic: dict[str, tuple[str, str]] = {}
    for k, r in enumerate(readers):
        wanted = None if topics is None else set(topics[k])
        for c in r.channels():
            if wanted is not None and c.topic not in wanted:
                continue
            where = f"{r.path}"
            if c.topic in by_topic and by_topic[c.topic][0] != c.schema:
                other_type, other = by_topic[c.topic]
                raise BadInput(f"{where}: topic {quote(c.topic)} carries {c.schema}, "
                               f"but {other} has it as {other_type}")
            by_topic.setdefault(c.topic, (c.schema, where))
            layout = r.layout(c.id)  # BadInput naming file, topic and schema if invalid
            if c.schema in by_name and by_name[c.schema][0] != layout:
                _, other_topic, other = by_name[c.schema]
                on = "" if other_topic == c.topic else f" on topic {quote(other_topic)}"
                raise BadInput(
                    f"{where}: topic {quote(c.topic)} has a definition of {c.schema} that "
                    f"differs from the one in {other}{on}; a log holds one definition per "
                    "type name, so copied together their messages would no longer decode")
            by_name.setdefault(c.schema, (layout, c.topic, where))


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
                           f"it has: {', '.join(quote(t)[1:-1] for t in reader.topics())}")
        check_definitions([reader], [topics])
        attachments = reader.attachments()
        with ctx.writer() as w:
            n = copy_messages(reader, w, topics, cfg.start_ns, cfg.end_ns)
            for a in attachments:
                w.attach(a.name, a.data, a.media_type, a.log_time_ns)
    return {"topics": len(topics), "messages": n}


@dataclass(frozen=True)
class MergeConfig:
    pass


@stage("merge", config=MergeConfig)
def merge_stage(ctx: StageContext, cfg: MergeConfig) -> dict:
    """All messages of all inputs in one log; a topic in two inputs must have one type, and
    a type name one definition."""
    readers: list[LogReader] = []
    try:
        for p in ctx.inputs:
            readers.append(LogReader(p))
        check_definitions(readers)
        attachments = [r.attachments() for r in readers]
        n = 0
        with ctx.writer() as w:
            for r, atts in zip(readers, attachments):
                n += copy_messages(r, w, r.topics())
                for a in atts:
                    w.attach(a.name, a.data, a.media_type, a.log_time_ns)
    finally:
        for r in readers:
            r.close()
    return {"inputs": len(readers), "messages": n}
