#!/usr/bin/env bash
# Side-by-side DPD speed, in one invocation (quote the ratios of one run: the machine is
# shared). Both codes run the same systems (rho=3, a=25, gamma=4.5, kT=1, FENE K=30
# R0=1.5, N=16, dt=0.01):
#   1. the reference melt (in.melt, 24 000 beads): LAMMPS on 1 core and with 2 OpenMP
#      threads; ours: criterion bench dpd_step/melt_24000_N16 (1 core) and
#      melt_24000_N16_2threads (two independent melts on 2 threads);
#   2. the coupling-style small-box loop (small_boxes.py, four ~3 000-bead boxes, each
#      advanced K=10 steps then its stress read back): LAMMPS through its Python library
#      on 1 core; ours: dpd_step/small_boxes_4x2992_K10 (1 core) and ..._2threads;
#   3. the 2D reference melt (in.melt2d_bench, the paper's micro model: n=4, FENE K=50 R0=1.5,
#      N=16, dt=0.005, 80x80, 25 600 beads, dimension 2): LAMMPS on 1 core; ours:
#      dpd_step/melt2d_25600_N16;
#   4. ours only: the LHMM micro boxes (ABC; flow-following vs plain periodic, 3D and 2D).
# Prints bead-steps/s and the ratios. Installs LAMMPS (pip wheel) into
# benches/peers/.venv if missing.
# Usage: benches/peers/run.sh [rounds]
#   rounds (default 1): repeat LAMMPS-then-ours this many times and print each round's
#   ratios and their medians (this shared machine varies by ±15 % from run to run, more
#   than most single optimisations; paired rounds keep the ratios honest).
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
cp "$here/in.melt" "$here/in.melt2d_bench" "$here/make_melt.py" "$here/make_melt2d_bench.py" \
  "$here/small_boxes.py" "$work/"
(cd "$work" && python3 make_melt.py 10 16 >/dev/null && mv melt.data melt_small.data \
  && python3 make_melt.py 20 16 >/dev/null && python3 make_melt2d_bench.py 80 16 >/dev/null)

# "Performance: ... 988.069 katom-step/s" or "... 1.365 Matom-step/s" -> atom-steps/s
perf_rate() {
  grep 'Performance' | tail -1 | python3 -c "
import re, sys
m = re.search(r'([0-9.]+) ([kM]?)atom-step/s', sys.stdin.read())
print(float(m.group(1)) * {'': 1, 'k': 1e3, 'M': 1e6}[m.group(2)])"
}

rounds="${1:-1}"
results="$work/rounds.txt"
: >"$results"
for round in $(seq "$rounds"); do
echo "== round $round of $rounds ==" >&2
echo "== LAMMPS melt, 1 core ==" >&2
out="$(cd "$work" && OMP_NUM_THREADS=1 LD_LIBRARY_PATH="$venv/lib" "${pin[@]}" \
  "$venv/bin/lmp" -in in.melt -log none -nocite)"
echo "$out" | grep -E "Loop time|Performance" >&2
lmp_melt1="$(echo "$out" | perf_rate)"

echo "== LAMMPS melt, 2 OpenMP threads ==" >&2
out="$(cd "$work" && OMP_NUM_THREADS=2 LD_LIBRARY_PATH="$venv/lib" \
  "$venv/bin/lmp" -sf omp -pk omp 2 -in in.melt -log none -nocite)"
echo "$out" | grep -E "Loop time|Performance" >&2
lmp_melt2="$(echo "$out" | perf_rate)"

echo "== LAMMPS small boxes (K=10), 1 core ==" >&2
out="$(cd "$work" && OMP_NUM_THREADS=1 LD_LIBRARY_PATH="$venv/lib" "${pin[@]}" \
  "$venv/bin/python" small_boxes.py 10)"
echo "$out" >&2
lmp_small1="$(echo "$out" | sed -nE 's/^K=10: .* ([0-9.]+) M bead-steps\/s.*/\1/p' \
  | python3 -c "import sys; print(float(sys.stdin.read()) * 1e6)")"

echo "== LAMMPS 2D melt, 1 core ==" >&2
out="$(cd "$work" && OMP_NUM_THREADS=1 LD_LIBRARY_PATH="$venv/lib" "${pin[@]}" \
  "$venv/bin/lmp" -in in.melt2d_bench -log none -nocite)"
echo "$out" | grep -E "Loop time|Performance" >&2
lmp_melt2d="$(echo "$out" | perf_rate)"

echo "== lhmm criterion bench dpd_step ==" >&2
ours="$(cd "$root" && cargo bench --bench dpd_step -- --noplot 2>&1)"
echo "$ours" | grep -E "^dpd_step|time:|thrpt:" >&2
rate() {
  echo "$ours" | grep -A3 "^dpd_step/$1\( \|$\)" | grep 'thrpt:' | head -1 | python3 -c "
import re, sys
m = re.search(r'\[\S+ \S+ (\S+) (\S+)/s', sys.stdin.read())
v, unit = float(m.group(1)), m.group(2)
print(v * {'elem': 1, 'Kelem': 1e3, 'Melem': 1e6, 'Gelem': 1e9}[unit])"
}
# Criterion runs the benches in one process; the 1-core ones are not pinned (the
# 2-thread ones need both cores), so run on an otherwise idle machine.
ours_melt1="$(rate melt_24000_N16)"
ours_melt2="$(rate melt_24000_N16_2threads)"
ours_small1="$(rate small_boxes_4x2992_K10)"
ours_small2="$(rate small_boxes_4x2992_K10_2threads)"
ours_abc1="$(rate abc_boxes_4x2992_K10)"
ours_melt2d="$(rate melt2d_25600_N16)"
micro="$(rate micro3d_flow_4x896_K10) $(rate micro3d_periodic_4x896_K10)"
micro="$micro $(rate micro2d_flow_4x1024_K10) $(rate micro2d_periodic_4x1024_K10)"
echo "$lmp_melt1 $lmp_melt2 $lmp_small1 $ours_melt1 $ours_melt2 $ours_small1" \
  "$ours_small2 $ours_abc1 $lmp_melt2d $ours_melt2d $micro" >>"$results"
done

python3 - "$results" <<'PY'
import statistics, sys
rows = [list(map(float, l.split())) for l in open(sys.argv[1]) if l.strip()]
M = 1e6
def table(r, title):
    lm1, lm2, ls1, om1, om2, os1, os2, oa1, l2d, o2d, f3, p3, f2, p2 = r
    print(title)
    print(f"{'':34s} {'LAMMPS':>10s} {'lhmm':>10s} {'ratio':>8s}")
    print(f"{'melt 24 000, 1 core (M/s)':34s} {lm1/M:10.3f} {om1/M:10.3f} {om1/lm1:7.2f}x")
    print(f"{'melt 24 000, 2 cores (M/s)':34s} {lm2/M:10.3f} {om2/M:10.3f} {om2/lm2:7.2f}x")
    print(f"{'small boxes K=10, 1 core (M/s)':34s} {ls1/M:10.3f} {os1/M:10.3f} {os1/ls1:7.2f}x")
    print(f"{'small boxes K=10, 2 cores (M/s)':34s} {'':>10s} {os2/M:10.3f}")
    print(f"{'ABC (LHMM) boxes, 1 core (M/s)':34s} {'':>10s} {oa1/M:10.3f}")
    print(f"{'2D melt 25 600, 1 core (M/s)':34s} {l2d/M:10.3f} {o2d/M:10.3f} {o2d/l2d:7.2f}x")
    print(f"{'micro 3D flow / periodic (M/s)':34s} {f3/M:10.3f} {p3/M:10.3f} {f3/p3:7.1%}")
    print(f"{'micro 2D flow / periodic (M/s)':34s} {f2/M:10.3f} {p2/M:10.3f} {f2/p2:7.1%}")
    print(f"parallel efficiency, 2 cores: lhmm melt {om2/(2*om1):.1%}, small boxes"
          f" {os2/(2*os1):.1%}; LAMMPS OpenMP melt {lm2/(2*lm1):.1%}")
for k, r in enumerate(rows):
    table(r, f"-- round {k + 1} --" if len(rows) > 1 else "")
if len(rows) > 1:
    def med(f):
        v = sorted(f(r) for r in rows)
        return f"{statistics.median(v):.2f} (range {v[0]:.2f}-{v[-1]:.2f})"
    print(f"-- medians over {len(rows)} rounds of the per-round ratios --")
    print(f"melt, 1 core:          {med(lambda r: r[3] / r[0])}x")
    print(f"melt, 2 cores:         {med(lambda r: r[4] / r[1])}x")
    print(f"small boxes, 1 core:   {med(lambda r: r[5] / r[2])}x")
    print(f"2D melt, 1 core:       {med(lambda r: r[9] / r[8])}x")
    print(f"2-core efficiency lhmm melt:  {med(lambda r: r[4] / (2 * r[3]))}")
    print(f"2-core efficiency lhmm small: {med(lambda r: r[6] / (2 * r[5]))}")
    print(f"micro 3D flow / periodic:     {med(lambda r: r[10] / r[11])}")
    print(f"micro 2D flow / periodic:     {med(lambda r: r[12] / r[13])}")
PY
