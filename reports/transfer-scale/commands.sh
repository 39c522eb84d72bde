#!/usr/bin/env bash
# The commands that produced reports/transfer-scale/ (issue 11 item 1: transfer at scale), from the repo root.
# The policy shipped until 1a00854 (full.toml seed 0) on JSBSim f16 with the same missions and trial seeds as its
# point-mass rows in reports/full-curriculum/results/ (full-s0: Table 1 missions x 100 trials;
# full-s0-hard: the `hard` preset, 300 missions per subgoal count 1-5, one trial each).
# Usage: bash reports/transfer-scale/commands.sh [ROW ...]   (default: jsbsim report)
set -euo pipefail
T=reports/transfer-scale
P=reports/full-curriculum/results
UH="${UH:-uav-harness}"
# the policy shipped when these results were made (committed as reports/full-curriculum/policies/full_s0.zip)
SHIPPED="${SHIPPED:-reports/full-curriculum/policies/full_s0.zip}"
row() {
  case "$1" in
    jsbsim)  # ~2,200 JSBSim missions: ~25 min with 2 workers on 2 free cores
      $UH evaluate --policy "$SHIPPED" --label full-s0:curriculum --random-missions hard --random-n 300 --trials 1 \
        --dynamics jsbsim --workers 2 --no-trajectories --out $T/results/jsbsim-full-s0-hard --json > $T/results/jsbsim-full-s0-hard.json
      $UH evaluate --policy "$SHIPPED" --label full-s0:curriculum --scenarios scenario1 scenario2 --trials 100 \
        --dynamics jsbsim --workers 2 --no-trajectories --out $T/results/jsbsim-full-s0 --json > $T/results/jsbsim-full-s0.json ;;
    report)
      $UH report $P/full-s0 $P/full-s0-hard $T/results/jsbsim-full-s0 $T/results/jsbsim-full-s0-hard --out $T \
        --title "Transfer at scale: the shipped policy on the point mass and on JSBSim f16, same missions" ;;
    shipped)  # today's shipped policy (full_margin.toml seed 2): the first 60 `hard` missions per subgoal count on
              # both backends (same missions and trial seeds; ~10 min of JSBSim with 2 workers) -> margin-s2/
      local m=$T/margin-s2/results; mkdir -p $m
      for b in pointmass jsbsim; do
        $UH evaluate --policy shipped --label margin-s2:curriculum --random-missions hard --random-n 60 --trials 1 \
          --dynamics $b --workers 2 --no-trajectories --out $m/$b-margin-s2-hard60 --json > $m/$b-margin-s2-hard60.json
      done
      $UH report $m/pointmass-margin-s2-hard60 $m/jsbsim-margin-s2-hard60 --out $T/margin-s2 \
        --title "Transfer of the shipped policy (full_margin.toml seed 2): 60 hard missions per count, both backends" ;;
    *) echo "unknown row $1" >&2; exit 2 ;;
  esac
}
rows=("$@")
[ ${#rows[@]} -gt 0 ] || rows=(jsbsim report)
mkdir -p $T/results
for r in "${rows[@]}"; do row "$r"; done
