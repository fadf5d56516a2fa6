#!/usr/bin/env bash
# The free swimmer with FCM: the runs behind the tables of docs/fcm.md ("The free
# swimmer") and BENCHMARKS.md ("Mobility solves per period"). Each run prints its summary;
# variants of the lattice-box scene are made with sed into $WORK. The scenes hold the
# seed's full model; the box study is of FCM without stresslets, set on the command line.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --quiet
WORK=${WORK:-target/fcm_free_swimmer}
mkdir -p "$WORK"
run() { echo "== $1"; ./target/release/wormsim run "$2" --out "$WORK/$1" --overwrite --set 'hydrodynamics=Fcm(())'; }
full() { echo "== $1"; ./target/release/wormsim run "$2" --out "$WORK/$1" --overwrite "${@:3}"; }
lattice=scenes/fcm/free_swimmer_lattice_box.ron
variant() { sed "$2" "$lattice" > "$WORK/$1.ron"; echo "$WORK/$1.ron"; }

run lattice_bdf2_300 "$lattice"
run lattice_bdf2_1200 "$(variant lattice_bdf2_1200 's/StepsPerPeriod(300)/StepsPerPeriod(1200)/')"
# The explicit scheme of the paper's supplement: 4000 steps per period, timed over 0.05.
run lattice_ab2_4000 "$(variant lattice_ab2_4000 's/scheme: Bdf2/scheme: Ab2/; s/StepsPerPeriod(300), duration: Periods(2.0)/StepsPerPeriod(4000), duration: Periods(0.05)/')"
run box_1.5L scenes/fcm/free_swimmer_box_1.5L.ron
run box_2L scenes/fcm/free_swimmer_box_2L.ron
full unbounded scenes/fcm/free_swimmer_unbounded.ron
# The seed's full model as the scene holds it (fast split), 3 periods, and the exact solve
# of the same model.
full lattice_full_fast "$lattice" --set 'time.duration=Periods(3.0)'
full lattice_full_exact "$lattice" --set 'time.duration=Periods(3.0)' --set 'hydrodynamics=Fcm((stresslets: true))'
