"""Read a wormsim sweep root in DuckDB through its hive partitions and compare with pyarrow.

  check_duckdb.py OUT --fields F1,F2 --combinations N

DuckDB reads read_parquet('OUT/**/worms/*.parquet', hive_partitioning = true,
hive_types = {F1: DOUBLE, ..}); every swept field must come back as a DOUBLE column, the frame must hold N distinct
combinations, and each combination's last com_x must equal the one pyarrow reads from
that run's own files (found by walking the field=value folders, read with pyarrow).
Exits non-zero with a message otherwise.
"""
import argparse
import glob
import os
import sys

import duckdb
import pyarrow.parquet as pq

p = argparse.ArgumentParser()
p.add_argument("out")
p.add_argument("--fields", required=True)
p.add_argument("--combinations", type=int, required=True)
args = p.parse_args()
fields = args.fields.split(",")


def fail(message):
    print(f"check_duckdb: {message}", file=sys.stderr)
    sys.exit(1)


# DuckDB guesses only integer and date types from folder names (11.3 stays text), so the
# query names the swept fields' type, as the README's query does.
hive_types = ", ".join(f"'{f}': DOUBLE" for f in fields)
source = (
    f"read_parquet('{args.out}/**/worms/*.parquet', hive_partitioning = true, "
    f"hive_types = {{{hive_types}}})"
)
types = {row[0]: row[1] for row in duckdb.sql(f"DESCRIBE SELECT * FROM {source}").fetchall()}
for field in fields:
    if field not in types:
        fail(f"no column {field}; the columns are {sorted(types)}")
    if types[field] != "DOUBLE":
        fail(f"{field} reads as {types[field]}, not as DOUBLE")

quoted = ", ".join(f'"{f}"' for f in fields)
rows = duckdb.sql(
    f"SELECT {quoted}, arg_max(com_x, time) AS last_x, count(*) AS n "
    f"FROM {source} GROUP BY ALL ORDER BY ALL"
).fetchall()
if len(rows) != args.combinations:
    fail(f"{len(rows)} distinct combinations of {fields}, expected {args.combinations}")

# The same numbers from each run's own files, keyed by the values in its folder names.
expected = {}
for worms in glob.glob(os.path.join(args.out, "**", "worms"), recursive=True):
    segments = dict(
        part.split("=", 1) for part in os.path.relpath(worms, args.out).split(os.sep) if "=" in part
    )
    key = tuple(float(segments[f]) for f in fields)
    table = pq.ParquetDataset(sorted(glob.glob(os.path.join(worms, "*.parquet")))).read(
        columns=["time", "com_x"]
    ).sort_by("time")
    expected[key] = (table.num_rows, table.column("com_x")[-1].as_py())

for row in rows:
    key, last_x, count = tuple(row[: len(fields)]), row[-2], row[-1]
    if key not in expected:
        fail(f"DuckDB's combination {key} is no run folder; the runs are {sorted(expected)}")
    if (count, last_x) != expected[key]:
        fail(f"{key}: DuckDB gives {count} rows, last com_x {last_x}; pyarrow {expected[key]}")
    print(dict(zip(fields, key)), "rows", count, "last com_x", last_x)
