#!/usr/bin/env bash
# The commands that produced reports/robustness/ (issue 11 items 2-4), run from the repo root.
# The robust policy: `uav-harness bench learn --config curriculum/full_robust.toml --seed 0
#   --out runs/robust_s0 --json` (750 s, robust-policy/bench_learn_full_robust_s0.json), its
#   final_policy.zip and card copied to policies/full_robust_s0.{zip,card.json}.
# Usage: bash reports/robustness/commands.sh [ROW ...]   (default: every row below)
set -euo pipefail
R=reports/robustness
UH="${UH:-uav-harness}"
ROBUST=$R/policies/full_robust_s0.zip
# "shipped" here is the policy shipped when these results were made (full.toml seed 0, committed as
# reports/full-curriculum/policies/full_s0.zip); SHIPPED=shipped measures today's shipped policy instead
SHIPPED="${SHIPPED:-reports/full-curriculum/policies/full_s0.zip}"
ev() {  # out label policy [evaluate flags...]: one evaluation folder + its JSON summary
  local out=$1 label=$2 policy=$3; shift 3
  $UH evaluate --policy "$policy" --label "$label" --no-trajectories --out "$out" --json "$@" > "$out.json"
}
severe100() {  # label policy: JSBSim, severe turbulence, 10 m/s wind at scale: scenario 2, 25 trials a case, and 100
               # random `hard` missions per count (1-5 subgoals) -> $R/label/severe-100{,-hard}
  ev $R/$1/severe-100 $1 $2 \
    --scenarios scenario2 --trials 25 --wind-mps 10 --wind-from-deg 270 --turbulence severe --dynamics jsbsim --workers 2
  ev $R/$1/severe-100-hard $1 $2 \
    --random-missions hard --random-n 100 --trials 1 --wind-mps 10 --wind-from-deg 270 --turbulence severe \
    --dynamics jsbsim --workers 2
}
row() {
  case "$1" in
    acceptance)  # moderate turbulence + 10 m/s wind on scenario 2, both backends (100 / 25 trials a case)
      for p in shipped scripted; do
        local pol=$p; [ $p = shipped ] && pol=$SHIPPED
        ev $R/acceptance/pm-$p-w10-mod $p $pol --scenarios scenario2 --trials 100 \
          --wind-mps 10 --wind-from-deg 270 --turbulence moderate
        ev $R/acceptance/jsb-$p-w10-mod $p $pol --scenarios scenario2 --trials 25 \
          --wind-mps 10 --wind-from-deg 270 --turbulence moderate --dynamics jsbsim --workers 1
      done
      ev $R/acceptance/jsb-robust_s0-w10-mod robust_s0 $ROBUST --scenarios scenario2 --trials 25 \
        --wind-mps 10 --wind-from-deg 270 --turbulence moderate --dynamics jsbsim --workers 1 ;;
    robust)  # the robust policy against the shipped (calm-trained) one, point mass
      local o=$R/robust-policy l="full-robust-s0:curriculum"
      ev $o/full-robust-s0 $l $ROBUST --scenarios scenario1 scenario2 scenario2_gentle --trials 100
      ev $o/full-robust-s0-hard $l $ROBUST --random-missions hard --random-n 300 --trials 1
      mkdir -p $o/validation
      ev $o/validation/full-robust-s0 $l $ROBUST --random-missions hard --random-n 100 --trials 1 --seed 5000
      for p in robust_s0 shipped scripted; do
        local pol=$p; [ $p = robust_s0 ] && pol=$ROBUST; [ $p = shipped ] && pol=$SHIPPED
        ev $o/pm-$p-w10-mod $p $pol --scenarios scenario1 scenario2 --trials 100 --wind-mps 10 --wind-from-deg 270 --turbulence moderate
        ev $o/pm-$p-w20-sev $p $pol --scenarios scenario1 scenario2 --trials 100 --wind-mps 20 --wind-from-deg 270 --turbulence severe
      done
      for p in robust_s0 shipped; do  # calm air on the lagged twin, the dynamics the robust policy trained on
        local pol=$p; [ $p = robust_s0 ] && pol=$ROBUST; [ $p = shipped ] && pol=$SHIPPED
        ev $o/pm-lag-$p-calm $p $pol --scenarios scenario1 scenario2 --trials 100 --twin lagged
        ev $o/pm-lag-$p-hard $p $pol --random-missions hard --random-n 300 --trials 1 --twin lagged
      done ;;
    curves)  # success vs wind and vs turbulence, both backends, 3 policies (robustness.png / .pdf / .md);
             # JSBSim cells at 5 trials a case as committed (JSBSIM_TRIALS=N for another count; flown cells are reused)
      $UH robustness --policy "$SHIPPED" scripted $ROBUST --label shipped scripted robust-s0 \
        --scenarios scenario2 --trials 30 --jsbsim-trials "${JSBSIM_TRIALS:-5}" --workers 2 --out $R ;;
    curves-shipped)  # the same curves for full_margin_fpa.toml seed 0 (shipped dbb2482 to the polish) alone -> shipped-fpa-s0/
      $UH robustness --policy reports/full-curriculum/policies/margin_fpa_s0.zip --label shipped-fpa-s0 \
        --scenarios scenario2 --trials 30 --jsbsim-trials "${JSBSIM_TRIALS:-5}" --workers 2 --out $R/shipped-fpa-s0 ;;
    curves-polish)  # the same curves for polish_wide.toml seed 2 (shipped after full_margin_fpa.toml seed 0) -> shipped-polish-s2/
      $UH robustness --policy reports/full-curriculum/policies/polish_wide_s2.zip --label shipped-polish-s2 \
        --scenarios scenario2 --trials 30 --jsbsim-trials "${JSBSIM_TRIALS:-5}" --workers 2 --out $R/shipped-polish-s2 ;;
    curves-economy)  # the same curves for polish_economy.toml seed 2 (shipped after polish_wide.toml seed 2) -> shipped-economy-s2/
      $UH robustness --policy reports/full-curriculum/policies/polish_economy_s2.zip --label shipped-economy-s2 \
        --scenarios scenario2 --trials 30 --jsbsim-trials "${JSBSIM_TRIALS:-5}" --workers 2 --out $R/shipped-economy-s2 ;;
    curves-economy-15)  # the same curves for polish_economy_15.toml seed 1 (shipped after polish_economy.toml seed 2)
                        # -> shipped-economy-15-s1/
      $UH robustness --policy reports/full-curriculum/policies/polish_economy_15_s1.zip --label shipped-economy-15-s1 \
        --scenarios scenario2 --trials 30 --jsbsim-trials "${JSBSIM_TRIALS:-5}" --workers 2 --out $R/shipped-economy-15-s1 ;;
    severe-detail)  # full_margin_fpa.toml seed 0's severe-turbulence JSBSim cell of the curves again, with each
                    # trial's termination_detail (the curves' cells predate that column) -> shipped-fpa-s0/severe-detail
      ev $R/shipped-fpa-s0/severe-detail shipped-fpa-s0 reports/full-curriculum/policies/margin_fpa_s0.zip \
        --scenarios scenario2 --trials 5 --wind-mps 10 --wind-from-deg 270 --turbulence severe --dynamics jsbsim --workers 2 ;;
    c172p)  # the second airframe's policy (reports/c172p-policy, seed 0; its card flies the c172p and scales the
             # missions) in wind 0-10 m/s and in turbulence with a 5 m/s wind, both backends -> c172p-s0/
      $UH robustness --policy reports/c172p-policy/policies/c172p_full_s0.zip --label c172p-s0 --scenarios scenario2 \
        --wind-speeds 0 5 10 --turbulence-wind-mps 5 --trials 30 --jsbsim-trials "${JSBSIM_TRIALS:-5}" --workers 2 \
        --out $R/c172p-s0 ;;
    severe-100)  # full_margin_fpa.toml seed 0 in severe turbulence on JSBSim at scale -> shipped-fpa-s0/severe-100{,-hard}
      severe100 shipped-fpa-s0 reports/full-curriculum/policies/margin_fpa_s0.zip ;;
    severe-100-economy)  # the same for polish_economy.toml seed 2 (shipped after polish_wide.toml seed 2)
      severe100 shipped-economy-s2 reports/full-curriculum/policies/polish_economy_s2.zip ;;
    severe-100-economy-15)  # the same for polish_economy_15.toml seed 1 (shipped after polish_economy.toml seed 2)
      severe100 shipped-economy-15-s1 reports/full-curriculum/policies/polish_economy_15_s1.zip ;;
    severe-100-polish)  # the same for polish_wide.toml seed 2 (shipped after full_margin_fpa.toml seed 0)
      severe100 shipped-polish-s2 reports/full-curriculum/policies/polish_wide_s2.zip ;;
    severe-detail-air-rates)  # the same cell flown with the wheel's f16 FCS reading rates against the air
                              # (jsbsim.rate_gyros = "air", as every JSBSim turbulence result before that option)
      local ac=/tmp/uav-harness-f16-air-rates.toml
      sed 's/^rate_gyros = "body" /rate_gyros = "air"  /' aircraft/f16.toml > $ac
      grep -q '^rate_gyros = "air"' $ac
      ev $R/shipped-fpa-s0/severe-detail-air-rates shipped-fpa-s0 reports/full-curriculum/policies/margin_fpa_s0.zip \
        --scenarios scenario2 --trials 5 --wind-mps 10 --wind-from-deg 270 --turbulence severe --dynamics jsbsim --workers 2 \
        --aircraft $ac ;;
    gust-loads)  # why severe turbulence ended JSBSim flights: n under held commands, frame by frame, both rate gyros (60 s)
      "${PY:-python}" $R/gust_loads.py --seeds 3 --csv $R/results/gust_loads.csv ;;
    *) echo "unknown row $1" >&2; exit 2 ;;
  esac
}
rows=("$@")
[ ${#rows[@]} -gt 0 ] || rows=(acceptance robust curves)
for r in "${rows[@]}"; do row "$r"; done
