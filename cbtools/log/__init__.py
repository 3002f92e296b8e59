"""All MCAP access: schema registry, CDR codecs, writer, reader, data frames.

>>> from cbtools.log import LogWriter, LogReader, read_frame, stamp
"""

from cbtools.log.frame import read_frame
from cbtools.log.reader import Attachment, ChannelInfo, LogMessage, LogReader, check_mcap_file
from cbtools.log.schema import SchemaRegistry, default_registry
from cbtools.log.writer import PROVENANCE_RECORD, LogWriter, Provenance, partial_path, stamp

__all__ = [
    "Attachment", "ChannelInfo", "LogMessage", "LogReader", "LogWriter", "PROVENANCE_RECORD",
    "Provenance", "SchemaRegistry", "check_mcap_file", "default_registry", "partial_path",
    "read_frame", "stamp", "to_ns",
]


def to_ns(stamp_msg) -> int:
    """builtin_interfaces/Time (object or dict) -> ns."""
    if isinstance(stamp_msg, dict):
        return int(stamp_msg["sec"]) * 1_000_000_000 + int(stamp_msg["nanosec"])
    return int(stamp_msg.sec) * 1_000_000_000 + int(stamp_msg.nanosec)
