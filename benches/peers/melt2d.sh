#!/usr/bin/env bash
# The paper's 2D FENE melt (docs/design.md §9) on LAMMPS, the independent engine, in the
# three conventions for the DPD pair force between bonded beads (special_bonds lj S12 S13
# S14: "1 1 1" = lhmm's model, "0 1 1" = the FENE/Kremer-Grest convention, "0 0 0" =
# LAMMPS' default), REPS seeds each: equilibrium Green-Kubo eta0, tau_w, bond length and
# R_ee (melt2d_gk.py). With RATES="r1 r2 ..." also Lees-Edwards shear at those rates (kT
# under shear and eta = -P_xy/rate, block means). One core per run (OMP_NUM_THREADS=1).
# Usage: benches/peers/melt2d.sh   (env: N=8 L=8 REPS=4 EQ=20000 STEPS=200000
#        CONVS="111 011 000" RATES="" SHEAR_STEPS=100000 BLOCK=10000 WORK=dir
#        FENE_LJ=1: bonds with LAMMPS' WCA term eps = sig = 1, chains laid with step 0.97)
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
venv="$here/.venv"
N="${N:-8}"; L="${L:-8}"; REPS="${REPS:-4}"; EQ="${EQ:-20000}"; STEPS="${STEPS:-200000}"
CONVS="${CONVS:-111 011 000}"; RATES="${RATES:-}"; SHEAR_STEPS="${SHEAR_STEPS:-100000}"
BLOCK="${BLOCK:-10000}"; FENE_LJ="${FENE_LJ:-0}"
lj=(); step=0.5; tag=""
if [ "$FENE_LJ" = 1 ]; then lj=(-var eps 1.0 -var sig 1.0); step=0.97; tag="_lj"; fi
if [ ! -x "$venv/bin/lmp" ]; then
  echo "installing LAMMPS into $venv ..." >&2
  python3 -m venv "$venv"
  "$venv/bin/pip" install -q lammps mpich numpy
fi
work="${WORK:-$(mktemp -d)}"
mkdir -p "$work"
lmp() { OMP_NUM_THREADS=1 LD_LIBRARY_PATH="$venv/lib" "$venv/bin/lmp" "$@" -log none -nocite; }
for conv in $CONVS; do
  s12=${conv:0:1}; s13=${conv:1:1}; s14=${conv:2:1}
  for rate in 0 $RATES; do
    dirs=()
    for rep in $(seq "$REPS"); do
      d="$work/N${N}_L${L}_sb${conv}${tag}_r${rate}_s${rep}"; mkdir -p "$d"; dirs+=("$d")
      [ -f "$d/done" ] && continue
      steps=$STEPS; [ "$rate" != 0 ] && steps=$SHEAR_STEPS
      (cd "$d" && python3 "$here/make_melt2d.py" "$L" "$N" "$((100 + rep))" melt.data "$step" >/dev/null &&
        lmp -in "$here/in.melt2d" -var data melt.data -var s12 "$s12" -var s13 "$s13" \
          -var s14 "$s14" -var seed "$((4270 + rep))" -var eq "$EQ" -var steps "$steps" \
          -var rate "$rate" -var block "$BLOCK" "${lj[@]}" | grep Performance | tail -1 && touch done)
    done
    echo "== N = $N, L = $L, special_bonds lj $s12 $s13 $s14, rate $rate${tag:+, FENE with WCA (eps = sig = 1)} =="
    if [ "$rate" = 0 ]; then
      "$venv/bin/python" "$here/melt2d_gk.py" "$L" 1.0 "${dirs[@]}"
    else
      # block means after the first block: kT (temp/deform), eta = -pxy/rate, bond length
      "$venv/bin/python" - "$rate" "${dirs[@]}" <<'PY'
import sys
import numpy as np
rate, dirs = float(sys.argv[1]), sys.argv[2:]
b = np.vstack([np.loadtxt(f"{d}/ts.txt")[1:] for d in dirs])
se = lambda x: np.std(x, ddof=1) / np.sqrt(len(x))
print(f"kT = {b[:,1].mean():.4f} +- {se(b[:,1]):.4f}, eta = {-b[:,2].mean()/rate:.3f} +- {se(b[:,2])/rate:.3f}, "
      f"bond = {b[:,3].mean():.4f}  ({len(b)} blocks)")
PY
    fi
  done
done
