"""Read a wormsim sweep directory as one polars frame through its hive partitions.

  check_sweep.py OUT --fields F1,F2 --combinations N

Exits non-zero with a message when a swept field is not a numeric column or the frame
does not hold N distinct combinations of them.
"""
import argparse
import sys

import polars as pl

p = argparse.ArgumentParser()
p.add_argument("out")
p.add_argument("--fields", required=True)
p.add_argument("--combinations", type=int, required=True)
args = p.parse_args()
fields = args.fields.split(",")


def fail(message):
    print(f"check_sweep: {message}", file=sys.stderr)
    sys.exit(1)


worms = pl.scan_parquet(f"{args.out}/**/worms/*.parquet", hive_partitioning=True).collect()
for field in fields:
    if field not in worms.columns:
        fail(f"no column {field}; the columns are {worms.columns}")
    if not worms.schema[field].is_numeric():
        fail(f"{field} reads as {worms.schema[field]}, not as a number")
found = worms.select(fields).unique().height
if found != args.combinations:
    fail(f"{found} distinct combinations of {fields}, expected {args.combinations}")
print(worms.group_by(fields).agg(pl.len(), pl.col("com_x").last()).sort(fields))
