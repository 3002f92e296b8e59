"""`cbtools export`: one topic as a parquet or CSV table, written atomically."""

from __future__ import annotations

from pathlib import Path

import polars as pl

from cbtools.errors import BadInput
from cbtools.log.atomic import AtomicFile
from cbtools.log.frame import read_frame

FORMATS = ("parquet", "csv")


def csv_ready(frame: pl.DataFrame) -> pl.DataFrame:
    """CSV holds no nested data: fixed-length lists become numbered columns (position_0, ...),
    ragged lists are joined with ';', structs JSON-encoded, bytes hex."""
    cols = []
    for name, dtype in frame.schema.items():
        col = frame[name]
        if isinstance(dtype, pl.List) and not isinstance(dtype.inner, (pl.List, pl.Struct)):
            lengths = col.list.len().unique()
            if len(lengths) == 1 and lengths[0] is not None and lengths[0] > 0:
                cols += [col.list.get(i).alias(f"{name}_{i}") for i in range(lengths[0])]
            else:
                cols.append(col.list.eval(pl.element().cast(pl.String)).list.join(";"))
        elif isinstance(dtype, (pl.List, pl.Struct)):
            cols.append(col.map_elements(str, return_dtype=pl.String))
        elif dtype == pl.Binary:
            cols.append(col.bin.encode("hex"))
        else:
            cols.append(col)
    return pl.DataFrame(cols)


def export_topic(log: Path, topic: str, fmt: str, output: Path, *, force: bool = False) -> int:
    from cbtools.stage import check_output

    if fmt not in FORMATS:
        raise BadInput(f"--format '{fmt}': expected one of {', '.join(FORMATS)}")
    check_output(output, [log], force)
    frame = read_frame(log, topic)
    table = frame if fmt == "parquet" else csv_ready(frame)
    with AtomicFile(output, force=force) as f:  # own temp file, no links, no lost outputs
        if fmt == "parquet":
            table.write_parquet(f)
        else:
            table.write_csv(f)
    return frame.height
