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
scale() {  # folder name policy: the point-mass rows' missions and trial seeds on JSBSim (`hard` x 300 missions per
           # count, Table 1 x 100 trials) -> folder/jsbsim-name-hard, folder/jsbsim-name (label name:curriculum)
  mkdir -p "$1"
  $UH evaluate --policy "$3" --label "$2:curriculum" --random-missions hard --random-n 300 --trials 1 \
    --dynamics jsbsim --workers 2 --no-trajectories --out "$1/jsbsim-$2-hard" --json > "$1/jsbsim-$2-hard.json"
  $UH evaluate --policy "$3" --label "$2:curriculum" --scenarios scenario1 scenario2 --trials 100 \
    --dynamics jsbsim --workers 2 --no-trajectories --out "$1/jsbsim-$2" --json > "$1/jsbsim-$2.json"
}
hard60() {  # name policy title: the first 60 `hard` missions per subgoal count on both backends (same missions and
            # trial seeds; ~10 min of JSBSim with 2 workers) -> $T/name/ (tables under results/, the report beside them)
  local m=$T/$1/results; mkdir -p "$m"
  for b in pointmass jsbsim; do
    $UH evaluate --policy "$2" --label "$1:curriculum" --random-missions hard --random-n 60 --trials 1 \
      --dynamics $b --workers 2 --no-trajectories --out "$m/$b-$1-hard60" --json > "$m/$b-$1-hard60.json"
  done
  $UH report "$m/pointmass-$1-hard60" "$m/jsbsim-$1-hard60" --out "$T/$1" \
    --title "Transfer of the shipped policy ($3): 60 hard missions per count, both backends"
}
row() {
  case "$1" in
    jsbsim)  # ~2,200 JSBSim missions: ~25 min with 2 workers on 2 free cores
      scale $T/results full-s0 "$SHIPPED" ;;
    report)
      $UH report $P/full-s0 $P/full-s0-hard $T/results/jsbsim-full-s0 $T/results/jsbsim-full-s0-hard --out $T \
        --title "Transfer at scale: the shipped policy on the point mass and on JSBSim f16, same missions" ;;
    scale-shipped)  # the same 2,200 JSBSim missions for full_margin_fpa.toml seed 0 (shipped before the polish) -> shipped-scale/
      scale $T/shipped-scale/results margin_fpa-s0 reports/full-curriculum/policies/margin_fpa_s0.zip ;;
    report-shipped)  # its report beside the point-mass rows of the same missions (reports/full-curriculum/results/variants/)
      local v=$P/variants/dbb2482-margin-fpa m=$T/shipped-scale/results
      $UH report $v/margin_fpa-s0 $v/margin_fpa-s0-hard $m/jsbsim-margin_fpa-s0 $m/jsbsim-margin_fpa-s0-hard --out $T/shipped-scale \
        --title "Transfer at scale: the shipped policy (full_margin_fpa.toml seed 0) on the point mass and on JSBSim f16" ;;
    scale-polish)  # the same 2,200 JSBSim missions for polish_wide.toml seed 2 (shipped after margin_fpa-s0) -> polish-scale/
      scale $T/polish-scale/results polish_wide-s2 reports/full-curriculum/policies/polish_wide_s2.zip ;;
    report-polish)  # its report beside the point-mass rows of the same missions (variants/0866cf8-polish-wide/)
      local v=$P/variants/0866cf8-polish-wide m=$T/polish-scale/results
      $UH report $v/polish_wide-s2 $v/polish_wide-s2-hard $m/jsbsim-polish_wide-s2 $m/jsbsim-polish_wide-s2-hard \
        --out $T/polish-scale \
        --title "Transfer at scale: the shipped policy (polish_wide.toml seed 2) on the point mass and on JSBSim f16" ;;
    scale-economy)  # the same 2,200 JSBSim missions for polish_economy.toml seed 2 (shipped after polish_wide-s2) -> economy-scale/
      scale $T/economy-scale/results polish_economy-s2 reports/full-curriculum/policies/polish_economy_s2.zip ;;
    report-economy)  # its report beside the point-mass rows of the same missions (variants/7da669e-polish-economy/)
      local v=$P/variants/7da669e-polish-economy m=$T/economy-scale/results
      $UH report $v/polish_economy-s2 $v/polish_economy-s2-hard $m/jsbsim-polish_economy-s2 \
        $m/jsbsim-polish_economy-s2-hard --out $T/economy-scale \
        --title "Transfer at scale: the shipped policy (polish_economy.toml seed 2) on the point mass and on JSBSim f16" ;;
    margin-s2)  # full_margin.toml seed 2 (shipped 3aaf101-dbb2482): 60 `hard` missions a count, both backends -> margin-s2/
      hard60 margin-s2 reports/full-curriculum/policies/margin_s2.zip "full_margin.toml seed 2" ;;
    shipped)  # full_margin_fpa.toml seed 0 (shipped before the polish), the same way -> margin-fpa-s0/
      hard60 margin-fpa-s0 reports/full-curriculum/policies/margin_fpa_s0.zip "full_margin_fpa.toml seed 0" ;;
    polish-economy-s2)  # polish_economy.toml seed 2 (polish_wide seed 2 fine-tuned with a price on fuel), the same way
      hard60 polish-economy-s2 reports/full-curriculum/policies/polish_economy_s2.zip "polish_economy.toml seed 2" ;;
    polish-economy-15-s1)  # polish_economy_15.toml seed 1 (polish_wide seed 2 fine-tuned at -0.15 per kg of fuel; shipped
                           # after polish_economy-s2), the same way
      hard60 polish-economy-15-s1 reports/full-curriculum/policies/polish_economy_15_s1.zip "polish_economy_15.toml seed 1" ;;
    scale-economy-15)  # the same 2,200 JSBSim missions for polish_economy_15.toml seed 1 -> economy-15-scale/
      scale $T/economy-15-scale/results polish_economy_15-s1 reports/full-curriculum/policies/polish_economy_15_s1.zip ;;
    report-economy-15)  # its report beside the point-mass rows of the same missions (variants/8891d54-polish-economy-15/)
      local v=$P/variants/8891d54-polish-economy-15 m=$T/economy-15-scale/results
      $UH report $v/polish_economy_15-s1 $v/polish_economy_15-s1-hard $m/jsbsim-polish_economy_15-s1 \
        $m/jsbsim-polish_economy_15-s1-hard --out $T/economy-15-scale \
        --title "Transfer at scale: the shipped policy (polish_economy_15.toml seed 1) on the point mass and on JSBSim f16" ;;
    polish-wide-s2)  # polish_wide.toml seed 2 (margin_fpa-s0 fine-tuned on wider missions; shipped since), the same way
      hard60 polish-wide-s2 reports/full-curriculum/policies/polish_wide_s2.zip "polish_wide.toml seed 2" ;;
    *) echo "unknown row $1" >&2; exit 2 ;;
  esac
}
rows=("$@")
[ ${#rows[@]} -gt 0 ] || rows=(jsbsim report)
mkdir -p $T/results
for r in "${rows[@]}"; do row "$r"; done
