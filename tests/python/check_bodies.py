"""Read the sphere, pillar and flow tables of a wormsim run with pyarrow and polars.

  check_bodies.py OUT --frames F --spheres S --pillars P --plane-nodes N

The run: spheres sedimenting (force -z) towards a held pillar below them, FCM, the flow
written on one z-plane at every frame but the first. Exits non-zero with a message on
the first mismatch.
"""
import argparse
import glob
import sys

import polars as pl
import pyarrow.parquet as pq

p = argparse.ArgumentParser()
p.add_argument("out")
p.add_argument("--frames", type=int, required=True)
p.add_argument("--spheres", type=int, required=True)
p.add_argument("--pillars", type=int, required=True)
p.add_argument("--plane-nodes", type=int, required=True)
args = p.parse_args()


def fail(message):
    print(f"check_bodies: {message}", file=sys.stderr)
    sys.exit(1)


units = {
    "spheres": {"x": "length", "vz": "length/time", "wx": "1/time"},
    "pillars": {"fz": "force", "tz": "force*length", "radius": "length"},
    "flow": {"i": "1", "x": "length", "uz": "length/time"},
}
for table, expected in units.items():
    parts = sorted(glob.glob(f"{args.out}/{table}/*.parquet"))
    if not parts:
        fail(f"no parts in {table}/")
    schema = pq.read_schema(parts[0])
    for column, unit in expected.items():
        field = schema.field(column)
        if field.metadata.get(b"unit") != unit.encode():
            fail(f"{table}.{column}: unit {field.metadata} instead of {unit}")
        if b"wormsim.scene" not in pq.read_metadata(parts[0]).metadata:
            fail(f"{parts[0]}: no scene in the metadata")

spheres = pl.read_parquet(f"{args.out}/spheres/*.parquet").sort("frame", "sphere")
if spheres.height != args.frames * args.spheres:
    fail(f"spheres: {spheres.height} rows, expected {args.frames * args.spheres}")
if spheres.schema["sphere"] != pl.UInt32 or spheres.schema["vz"] != pl.Float64:
    fail(f"spheres: types {spheres.schema}")
# Each sphere falls, and its displacement between frames is its velocity times the time.
for s in range(args.spheres):
    track = spheres.filter(pl.col("sphere") == s)
    dz = track["z"].diff().drop_nulls()
    dt = track["time"].diff().drop_nulls()
    vz = track["vz"][1:]
    if not (dz < 0).all():
        fail(f"sphere {s} does not fall: {dz.to_list()}")
    slip = ((dz / dt - vz).abs() / vz.abs()).max()
    if slip > 0.02:
        fail(f"sphere {s}: dz/dt differs from vz by {slip:.3g}")

pillars = pl.read_parquet(f"{args.out}/pillars/*.parquet")
if pillars.height != args.frames * args.pillars:
    fail(f"pillars: {pillars.height} rows, expected {args.frames * args.pillars}")
if pillars.select(pl.col("x", "y", "z").n_unique()).row(0) != (1, 1, 1):
    fail("a pillar moved")
# The sinking spheres drag the fluid down past the pillar: its support holds it up.
later = pillars.filter(pl.col("frame") > 0)
if not (later["fz"] > 0).all():
    fail(f"holding force fz not upward: {later['fz'].to_list()}")

flow = pl.read_parquet(f"{args.out}/flow/*.parquet")
frames = flow["frame"].unique().sort().to_list()
if frames != list(range(1, args.frames)):
    fail(f"flow frames {frames}, expected 1..{args.frames - 1}")
per_frame = flow.group_by("frame").len()["len"].unique().to_list()
if per_frame != [args.plane_nodes]:
    fail(f"flow: {per_frame} nodes per frame, expected {args.plane_nodes}")
if flow["z"].n_unique() != 1 or flow["k"].n_unique() != 1:
    fail("flow: not one z-plane")
# The flow is fastest (downward) near the spheres, which sit in the plane.
if flow["uz"].min() >= 0 or flow["uz"].min() > -0.5 * spheres["vz"].abs().max():
    fail(f"flow: uz min {flow['uz'].min()} against sphere speeds {spheres['vz'].abs().max()}")
print(f"spheres, pillars and flow read back: {spheres.height}, {pillars.height}, {flow.height} rows")
