"""The run log: one MCAP file per run, JSON messages, written crash-safely; and its reader.

:mod:`.contract` (the topics and fields, the writer), :mod:`.records` (the metadata records),
:mod:`.reading` (read back, every CRC checked), :mod:`.recover` (salvage a log cut short). The
topics, fields and records are the log contract (docs: the log contract): other tools read them,
so extend, never break.
"""

from ..errors import LogCorrupt, LogExists
from .contract import (
    CHUNK_BYTES,
    MAGIC,
    NEWER_TOPICS,
    NS,
    PLAN_TOPICS,
    TOPICS,
    Filtered,
    LogWriter,
    encode_json,
    is_log,
    open_log,
    part_stem,
    schema_of,
    write_run,
)  # fmt: skip
from .reading import RunLog, read_run
from .records import describe_run, model_metadata, summary_record
from .recover import INPUT_TOPICS, recover

__all__ = [
    "CHUNK_BYTES", "INPUT_TOPICS", "MAGIC", "NEWER_TOPICS", "NS", "PLAN_TOPICS", "TOPICS", "Filtered", "LogCorrupt",
    "LogExists", "LogWriter", "RunLog", "describe_run", "encode_json", "is_log", "model_metadata", "open_log",
    "part_stem", "read_run", "recover", "schema_of", "summary_record", "write_run",
]  # fmt: skip
