"""The tables of docs/paper.md from two sweep roots of one figure: the seed's full model
and RPY (`wormsim analyze ROOT` first, which writes ROOT/analysis.parquet), joined on the
swept fields, as Markdown.

    python docs/paper_tables.py FULL_ROOT RPY_ROOT [--free-full W=V0,.. --free-rpy W=V0,..]

V0 is the free swimmer's V/(f L) at the row's W, for the columns V/V0.

Needs polars (the test suite's environment, target/py-venv, has it).
"""

import argparse

import polars as pl

GAITS = {
    "diagonal_one_stroke": "1-1",
    "diagonal_several_strokes": "diag-m",
    "weaving_column": "column",
    "diagonal_2_1": "2-1",
    "between_rows": "rows",
    "loops": "loops",
    "in_place": "in place",
    "switching": "switch",
    "unclassified": "?",
}

FIELDS = {
    "worms.0.bending.WormNumber": "W",
    "pillars.0.spacing_over_length": "q/L",
}


def speeds(text):
    return {float(w): float(v) for w, v in (p.split("=") for p in text.split(","))}


def load(root):
    table = pl.read_parquet(f"{root}/analysis.parquet")
    return table.drop([c for c in table.columns if c == "hydrodynamics"])


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("full")
    parser.add_argument("rpy")
    parser.add_argument("--free-full", type=speeds)
    parser.add_argument("--free-rpy", type=speeds)
    args = parser.parse_args()
    full, rpy = load(args.full), load(args.rpy)
    keys = [c for c in FIELDS if c in full.columns]
    joined = full.join(rpy, on=keys, how="full", suffix="_rpy", coalesce=True).sort(keys)
    header = [FIELDS[k] for k in keys] + [
        "V/(fL)",
        "sqrt(2) q/L",
        "gait",
    ]
    if args.free_full:
        header.append("V/V0")
    header += ["E", "RPY V/(fL)", "RPY gait"]
    if args.free_rpy:
        header.append("RPY V/V0")
    print("| " + " | ".join(header) + " |")
    print("|" + "---|" * len(header))

    def number(value, digits):
        return "-" if value is None else f"{value:.{digits}f}"

    for row in joined.iter_rows(named=True):
        cells = [f"{row[k]:g}" for k in keys]
        cells += [
            number(row.get("speed_over_fl"), 4),
            number(row.get("locked_speed_over_fl"), 4),
            GAITS.get(row.get("gait"), "failed" if row.get("gait") is None else row["gait"]),
        ]
        w = row.get("worms.0.bending.WormNumber")
        if args.free_full:
            v = row.get("speed_over_fl")
            cells.append("-" if v is None else f"{v / args.free_full[w]:.2f}")
        cells += [
            number(row.get("efficiency"), 3),
            number(row.get("speed_over_fl_rpy"), 4),
            GAITS.get(row.get("gait_rpy"), "-" if row.get("gait_rpy") is None else row["gait_rpy"]),
        ]
        if args.free_rpy:
            v = row.get("speed_over_fl_rpy")
            cells.append("-" if v is None else f"{v / args.free_rpy[w]:.2f}")
        print("| " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
