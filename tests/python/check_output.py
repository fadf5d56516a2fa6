"""Read a wormsim run directory with pyarrow and polars and check it against the scene.

  check_output.py OUT --frames F --beads N --worms W --steps S

Exits non-zero with a message on the first mismatch: row counts, column types, the
centre of mass against the mean of the bead positions, the key-value metadata.
"""
import argparse
import glob
import sys

import polars as pl
import pyarrow.parquet as pq

p = argparse.ArgumentParser()
p.add_argument("out")
p.add_argument("--frames", type=int, required=True)
p.add_argument("--beads", type=int, required=True)
p.add_argument("--worms", type=int, required=True)
p.add_argument("--steps", type=int, required=True)
args = p.parse_args()


def fail(message):
    print(f"check_output: {message}", file=sys.stderr)
    sys.exit(1)


# pyarrow: every part is a complete file with the run's metadata and the schema's types.
for table in ("beads", "worms", "steps"):
    parts = sorted(glob.glob(f"{args.out}/{table}/*.parquet"))
    if not parts:
        fail(f"no parts in {table}/")
    if glob.glob(f"{args.out}/{table}/*.tmp"):
        fail(f"an unfinished .tmp part is left in {table}/")
    for part in parts:
        meta = pq.read_metadata(part).metadata
        for key in (b"wormsim.version", b"wormsim.scene", b"wormsim.settings"):
            if key not in meta:
                fail(f"{part}: metadata lacks {key.decode()}")
        if b"Scene(" not in meta[b"wormsim.scene"]:
            fail(f"{part}: wormsim.scene does not hold the scene text")

beads_arrow = pq.read_table(f"{args.out}/beads")
expected_types = {"frame": "uint64", "step": "uint64", "time": "double", "worm": "uint32",
                  "bead": "uint32", "x": "double", "tx": "double", "vx": "double", "wz": "double"}
for name, kind in expected_types.items():
    got = str(beads_arrow.schema.field(name).type)
    if got != kind:
        fail(f"beads.{name} is {got}, expected {kind}")
unit = beads_arrow.schema.field("x").metadata.get(b"unit")
if unit != b"length":
    fail(f"beads.x unit metadata is {unit!r}")

# polars: the same data as a lazy scan over every part.
beads = pl.scan_parquet(f"{args.out}/beads/*.parquet").collect()
worms = pl.scan_parquet(f"{args.out}/worms/*.parquet").collect()
steps = pl.scan_parquet(f"{args.out}/steps/*.parquet").collect()
if beads.height != args.frames * args.beads:
    fail(f"beads has {beads.height} rows, expected {args.frames} frames x {args.beads} beads")
if worms.height != args.frames * args.worms:
    fail(f"worms has {worms.height} rows, expected {args.frames * args.worms}")
if steps.height != args.steps:
    fail(f"steps has {steps.height} rows, expected {args.steps}")
if beads["frame"].n_unique() != args.frames or beads["frame"].min() != 0:
    fail("frames are not numbered 0..F-1")
if steps["step"].to_list() != list(range(1, args.steps + 1)):
    fail("steps are not 1..S in order")
if (steps["max_residual_over_dl"] >= 3.1e-4).any():
    fail("a step was accepted above the constraint tolerance")

com = beads.group_by(["frame", "worm"]).agg(
    pl.col("x").mean().alias("mx"), pl.col("y").mean().alias("my"), pl.col("z").mean().alias("mz"))
joined = worms.join(com, on=["frame", "worm"])
if joined.height != worms.height:
    fail("worm rows and bead rows do not cover the same frames")
worst = joined.select(
    ((pl.col("com_x") - pl.col("mx")).abs().max()).alias("dx"),
    ((pl.col("com_y") - pl.col("my")).abs().max()).alias("dy"),
    ((pl.col("com_z") - pl.col("mz")).abs().max()).alias("dz"),
).row(0)
if max(worst) > 1e-9:
    fail(f"com differs from the mean bead position by {max(worst)}")
heads = beads.filter(pl.col("bead") == 0).join(worms, on=["frame", "worm"])
if (heads["x"] - heads["head_x"]).abs().max() > 0:
    fail("head_x is not bead 0's x")
print(f"ok: {beads.height} bead rows, {worms.height} worm rows, {steps.height} step rows")
