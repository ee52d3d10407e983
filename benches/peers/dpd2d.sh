#!/usr/bin/env bash
# Validates the 2D DPD engine against LAMMPS, side by side (docs/design.md §3, §9): the
# plain 2D fluid at the paper's micro parameters (n = 4, a = 25, gamma = 4.5, kT = 1,
# r_c = 1, dt = 0.005, velocity Verlet) in an L x L box, on both codes with the same
# protocol -- LAMMPS `in.dpd2d` (dimension 2, pair_style dpd, fix enforce2d; shear by a
# deforming cell with velocity remap, LAMMPS's Lees-Edwards) and ours
# `examples/dpd_fluid_2d.rs` (a 2D Lees-Edwards box):
#   1. equilibrium (rate 0): kT and pressure p = -(sigma_xx + sigma_yy)/2;
#   2. simple shear at RATE: kT, p and eta = sigma_xy / rate (LAMMPS: -P_xy / rate).
# Each code runs REPS independent seeds; each run gives block means (blocks of BLOCK
# steps after EQ steps of equilibration); the script prints mean +- standard error over
# all blocks of all seeds for each code and the difference in combined standard errors.
# Installs LAMMPS (pip wheel) into benches/peers/.venv if missing, as run.sh does.
# Usage: benches/peers/dpd2d.sh   (env: L=16 RATE=0.5 REPS=3 EQ=4000 STEPS=30000 BLOCK=2000)
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/../.." && pwd)"
venv="$here/.venv"
L="${L:-16}"; RATE="${RATE:-0.5}"; REPS="${REPS:-3}"
EQ="${EQ:-4000}"; STEPS="${STEPS:-30000}"; BLOCK="${BLOCK:-2000}"

if [ ! -x "$venv/bin/lmp" ]; then
  echo "installing LAMMPS into $venv ..." >&2
  python3 -m venv "$venv"
  "$venv/bin/pip" install -q lammps mpich
fi
(cd "$root" && cargo build --release --example dpd_fluid_2d >&2)
ours="$root/target/release/examples/dpd_fluid_2d"

work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
for rate in 0 "$RATE"; do
  for rep in $(seq "$REPS"); do
    seed=$((4270 + rep))
    echo "== rate $rate, seed $seed: LAMMPS ==" >&2
    (cd "$work" && rm -f blocks.txt && OMP_NUM_THREADS=1 LD_LIBRARY_PATH="$venv/lib" \
      "$venv/bin/lmp" -in "$here/in.dpd2d" -var L "$L" -var rate "$rate" -var seed "$seed" \
      -var eq "$EQ" -var steps "$STEPS" -var block "$BLOCK" -log none -nocite \
      | grep -E "Performance" >&2 || true
     # LAMMPS: step temp press pxy -> kT p sigma_xy = -pxy
     grep -v '^#' blocks.txt | awk -v r="$rate" '{print "lammps", r, $2, $3, -$4}' >>"$work/all.txt")
    echo "== rate $rate, seed $seed: lhmm ==" >&2
    "$ours" --side "$L" --rate "$rate" --seed "$seed" --eq "$EQ" --steps "$STEPS" \
      --block "$BLOCK" | tee /dev/stderr | awk -v r="$rate" '/^BLOCK/ {print "lhmm", r, $3, $4, $5}' \
      >>"$work/all.txt"
  done
done
python3 - "$work/all.txt" "$RATE" "$L" <<'PY'
import math, sys
rows = [l.split() for l in open(sys.argv[1])]
rate, side = float(sys.argv[2]), sys.argv[3]
def stat(code, r, col):
    x = [float(l[col]) for l in rows if l[0] == code and float(l[1]) == r]
    m = sum(x) / len(x)
    return m, math.sqrt(sum((v - m) ** 2 for v in x) / (len(x) - 1) / len(x)), len(x)
print(f"2D DPD fluid, L = {side}, n = 4, a = 25, gamma = 4.5, kT = 1, dt = 0.005")
print(f"{'quantity':<22}{'LAMMPS':>22}{'lhmm':>22}{'diff/SE':>10}")
for r, name, col, scale in [(0.0, "kT (eq)", 2, 1), (0.0, "p (eq)", 3, 1),
                            (rate, "kT (shear)", 2, 1), (rate, "p (shear)", 3, 1),
                            (rate, f"eta (rate {rate})", 4, 1 / rate)]:
    (a, ea, na), (b, eb, nb) = stat("lammps", r, col), stat("lhmm", r, col)
    a, ea, b, eb = a * scale, ea * scale, b * scale, eb * scale
    z = (b - a) / math.hypot(ea, eb)
    print(f"{name:<22}{a:>12.5f} ± {ea:<8.5f}{b:>12.5f} ± {eb:<8.5f}{z:>10.2f}   ({na}/{nb} blocks)")
PY
