#!/usr/bin/env bash
# Side-by-side DPD speed: the LAMMPS reference melt (in.melt: rho=3, a=25, gamma=4.5,
# kT=1, FENE K=30 R0=1.5, N=16, 24 000 beads, dt=0.01) and our criterion bench `dpd_step`
# on the same system, in one invocation, both on one core. Prints bead-steps/s and the
# ratio. Installs LAMMPS (pip wheel) into benches/peers/.venv if missing.
# Usage: benches/peers/run.sh    (the machine is shared: quote the ratio of one run)
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/../.." && pwd)"
venv="$here/.venv"
pin=()
if command -v taskset >/dev/null 2>&1; then pin=(taskset -c 0); fi

if [ ! -x "$venv/bin/lmp" ]; then
  echo "installing LAMMPS into $venv ..." >&2
  python3 -m venv "$venv"
  "$venv/bin/pip" install -q lammps mpich
fi

work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
cp "$here/in.melt" "$here/make_melt.py" "$work/"
(cd "$work" && python3 make_melt.py 20 16 >/dev/null)

echo "== LAMMPS (1 core) ==" >&2
lmp_out="$(cd "$work" && OMP_NUM_THREADS=1 LD_LIBRARY_PATH="$venv/lib" "${pin[@]}" "$venv/bin/lmp" -in in.melt -log none -nocite)"
echo "$lmp_out" | grep -E "Loop time|Performance" >&2
# The last Performance line is the 2000-step production run.
lmp_katom="$(echo "$lmp_out" | grep 'Performance' | tail -1 | sed -E 's/.* ([0-9.]+) katom-step\/s.*/\1/')"
lmp_rate="$(python3 -c "print($lmp_katom * 1e3)")"

echo "== lhmm dpd_step (1 core) ==" >&2
ours_out="$(cd "$root" && "${pin[@]}" cargo bench --bench dpd_step -- --noplot 2>&1)"
echo "$ours_out" | grep -E "time:|thrpt:" >&2
ours_rate="$(echo "$ours_out" | grep 'thrpt:' | tail -1 | python3 -c "
import re, sys
m = re.search(r'\[\S+ \S+ (\S+) (\S+)/s', sys.stdin.read())
v, unit = float(m.group(1)), m.group(2)
print(v * {'elem': 1, 'Kelem': 1e3, 'Melem': 1e6, 'Gelem': 1e9}[unit])")"

python3 - "$lmp_rate" "$ours_rate" <<'PY'
import sys
lmp, ours = map(float, sys.argv[1:])
print(f"LAMMPS  : {lmp/1e6:8.3f} M bead-steps/s (1 core)")
print(f"lhmm    : {ours/1e6:8.3f} M bead-steps/s (1 core)")
print(f"ratio   : {ours/lmp:8.2f} x LAMMPS")
PY
