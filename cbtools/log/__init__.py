"""All MCAP access: schema registry, CDR codecs, writer, reader, data frames.

>>> from cbtools.log import LogWriter, LogReader, read_frame, stamp
"""

from cbtools.log.atomic import partial_path
from cbtools.log.chunks import check_mcap_file
from cbtools.log.frame import read_frame
from cbtools.log.reader import Attachment, ChannelInfo, LogMessage, LogReader
from cbtools.log.schema import SchemaRegistry, default_registry
from cbtools.log.writer import PROVENANCE_RECORD, LogWriter, Provenance, stamp, to_ns

__all__ = [
    "PROVENANCE_RECORD",
    "Attachment",
    "ChannelInfo",
    "LogMessage",
    "LogReader",
    "LogWriter",
    "Provenance",
    "SchemaRegistry",
    "check_mcap_file",
    "default_registry",
    "partial_path",
    "read_frame",
    "stamp",
    "to_ns",
]
