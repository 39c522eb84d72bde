#!/usr/bin/env bash
# The commands that produced reports/beyond-training/, from the repo root: the policy shipped until the polish
# (full_margin_fpa.toml seed 0; $SHIPPED) on missions that no stage of its training draws (curriculum/random_missions.toml
# presets `long`, `short_legs`, `altitude_wide`: each changes one thing of `hard` past its curriculum's last stage;
# the polished policies (rows polish, jsbsim-polish) trained on the last two, so for them only `long` lies beyond), beside the scripted guidance pilot on the same
# missions (is a mission flyable at all?) and on JSBSim f16 (does it transfer?). One trial per mission, mission
# seed 0 (the same missions for every policy and backend).
# Usage: bash reports/beyond-training/commands.sh [ROW ...]   (default: every row)
set -euo pipefail
B=reports/beyond-training
R=$B/results
UH="${UH:-uav-harness}"
SHIPPED="${SHIPPED:-reports/full-curriculum/policies/margin_fpa_s0.zip}"  # shipped dbb2482 until the polish (now polish_wide_s2.zip)
PRESETS=(long short_legs altitude_wide)
mkdir -p "$R"
ev() {  # name label policy backend n: the three presets, n missions per subgoal count -> $R/name
  $UH evaluate --policy "$3" --label "$2" --random-missions "${PRESETS[@]}" --random-n "$5" --trials 1 \
    --dynamics "$4" --workers 2 --no-trajectories --out "$R/$1" --json > "$R/$1.json"
}
range_presets() {  # policy names under reports/full-curriculum/policies: the range missions (`long`'s geometry, 12 / 16
                  # / 20 subgoals, 100 each, 4,000 steps) and the three presets (200 per count) of each
  local P=reports/full-curriculum/policies x l
  for x in "$@"; do
    l="${x%_s*}-s${x##*_s}:curriculum"
    $UH evaluate --policy "$P/$x.zip" --label "$l" --random-missions long --random-subgoals 12 16 20 --random-n 100 \
      --trials 1 --max-episode-steps 4000 --workers 2 --no-trajectories --out "$R/range-$x" --json > "$R/range-$x.json"
    ev "pointmass-$x" "$l" "$P/$x.zip" pointmass 200
  done
}
row() {
  case "$1" in
    pointmass)  # 200 missions per count, ~1 min
      ev pointmass-shipped margin_fpa-s0:curriculum "$SHIPPED" pointmass 200
      ev pointmass-scripted scripted scripted pointmass 200 ;;
    jsbsim)  # the first 60 of those missions per count on JSBSim (the draws of a count do not depend on n beyond it)
      ev jsbsim-shipped margin_fpa-s0:curriculum "$SHIPPED" jsbsim 60 ;;
    pointmass60)  # the same 60 per count on the point mass, for a like-for-like transfer gap
      ev pointmass-shipped-60 margin_fpa-s0:curriculum "$SHIPPED" pointmass 60 ;;
    lagged)  # the same 60 per count on the lagged point-mass twin (bank and load-factor lags, CL_max and the transonic
             # drag rise fitted to JSBSim: docs/jsbsim.md 5.4): which twin difference the JSBSim gap comes from
      $UH evaluate --policy "$SHIPPED" --label margin_fpa-s0:curriculum --random-missions "${PRESETS[@]}" --random-n 60 \
        --trials 1 --twin lagged --no-trajectories --out "$R/pointmass-lagged-shipped-60" --json > "$R/pointmass-lagged-shipped-60.json" ;;
    seeds)  # the shipped method's other seeds (1-thread seeds 1-2, 2-thread seeds 0-2), 200 per count: the seed spread
      P=reports/full-curriculum/policies
      for x in margin_fpa_s1 margin_fpa_s2 margin_fpa_t2_s0 margin_fpa_t2_s1 margin_fpa_t2_s2; do
        ev "pointmass-$x" "${x%_s*}-s${x##*_s}:curriculum" "$P/$x.zip" pointmass 200
      done ;;
    wide)  # curriculum/full_margin_wide_t2.toml's seeds (stage 2 trained on 8-45 km legs and 1.5-11.5 km goals)
      P=reports/full-curriculum/policies
      for S in 0 1 2; do ev "pointmass-margin_wide_t2_s$S" "margin_wide_t2-s$S:curriculum" "$P/margin_wide_t2_s$S.zip" pointmass 200; done ;;
    polish)  # curriculum/polish_wide.toml's seeds (margin_fpa_s0 fine-tuned on 8-45 km legs and 1.5-11.5 km goals), 200
             # per count: for them `short_legs` and `altitude_wide` lie inside training, `long` still beyond it
      P=reports/full-curriculum/policies
      for S in 0 1 2; do ev "pointmass-polish_wide_s$S" "polish_wide-s$S:curriculum" "$P/polish_wide_s$S.zip" pointmass 200; done ;;
    polish-long)  # a second fine-tuning of the shipped policy with 2-10 goals (curriculum/polish_long.toml), 200 per
                  # count; trained (~2.5 min a seed at 1 thread, 2 side by side) with
                  #   uav-harness train --config curriculum/polish_long.toml \
                  #     --init reports/full-curriculum/policies/polish_wide_s2.zip --run-dir runs/pl_sS --seed S
                  # (seeds 0-1 trained at ff58dc2 from a copy of the config committed at ab5bb55, seed 2 at ab5bb55)
      P=reports/full-curriculum/policies
      for S in 0 1 2; do ev "pointmass-polish_long_s$S" "polish_long-s$S:curriculum" "$P/polish_long_s$S.zip" pointmass 200; done ;;
    polish-again)  # the control: polish_wide.toml itself once more from the shipped policy (the same 2-6 goals), 200 per
                   # count; trained (~1.5 min a seed) with
                   #   uav-harness train --config curriculum/polish_wide.toml \
                   #     --init reports/full-curriculum/policies/polish_wide_s2.zip --run-dir runs/pw2_sS --seed S
      P=reports/full-curriculum/policies
      for S in 0 1 2; do ev "pointmass-polish_wide2_s$S" "polish_wide2-s$S:curriculum" "$P/polish_wide2_s$S.zip" pointmass 200; done ;;
    range)  # how far past `long` the 1,000 kg of fuel reach: the policy shipped when it was measured (polish_wide seed 2;
            # results folder range-shipped) and the scripted pilot on `long`'s geometry with 12, 16 and 20 subgoals, 100
            # missions per count, 4,000 steps allowed (~1 min)
      for x in shipped scripted; do
        p=$x; [ $x = shipped ] && p=reports/full-curriculum/policies/polish_wide_s2.zip
        $UH evaluate --policy $p --random-missions long --random-subgoals 12 16 20 --random-n 100 --trials 1 \
          --max-episode-steps 4000 --workers 2 --no-trajectories --out "$R/range-$x" --json > "$R/range-$x.json"
      done ;;
    jsbsim-range)  # polish_wide seed 2 (shipped when measured) on JSBSim f16, the first 60 of the range missions at 12 and
                   # 16 subgoals (~4 min); jsbsim-range-economy: the same for polish_economy seed 2 (shipped since)
      $UH evaluate --policy reports/full-curriculum/policies/polish_wide_s2.zip --random-missions long \
        --random-subgoals 12 16 --random-n 60 --trials 1 --max-episode-steps 4000 --dynamics jsbsim --workers 2 \
        --no-trajectories --out "$R/range-shipped-jsbsim" --json > "$R/range-shipped-jsbsim.json" ;;
    jsbsim-range-economy)
      $UH evaluate --policy reports/full-curriculum/policies/polish_economy_s2.zip \
        --label polish_economy-s2:curriculum --random-missions long --random-subgoals 12 16 --random-n 60 --trials 1 \
        --max-episode-steps 4000 --dynamics jsbsim --workers 2 --no-trajectories \
        --out "$R/range-polish_economy_s2-jsbsim" --json > "$R/range-polish_economy_s2-jsbsim.json" ;;
    polish-fuel)  # polish-again with a tank that may start short (curriculum/polish_fuel.toml: 20-100 % of the 1,000 kg at
                  # each training episode's start): does it teach economy? The range missions and the three presets;
                  # trained (~1.5 min a seed) at d48defe with
                  #   uav-harness train --config curriculum/polish_fuel.toml \
                  #     --init reports/full-curriculum/policies/polish_wide_s2.zip --run-dir runs/pf_sS --seed S
      range_presets polish_fuel_s0 polish_fuel_s1 polish_fuel_s2 ;;
    economy)  # a price on fuel (curriculum/polish_economy.toml, -0.06 per kg; polish_economy_02 and _10: -0.02 and -0.1),
              # each from the shipped polish_wide seed 2 as polish-again: the range missions and the three presets.
              # The price was chosen on these range missions (one seed per price first); range-heldout checks it on
              # others. Trained (~1.5 min a seed) at 7da669e with
              #   uav-harness train --config curriculum/polish_economy[_02|_10].toml \
              #     --init reports/full-curriculum/policies/polish_wide_s2.zip --run-dir runs/NAME --seed S
      range_presets polish_economy_s0 polish_economy_s1 polish_economy_s2 polish_economy_02_s0 polish_economy_02_s1 \
        polish_economy_02_s2 polish_economy_10_s0 ;;
    range-heldout)  # the range check on other missions (mission seed 7000), for the polish_economy seeds, the policy
                    # they start from (polish_wide_s2) and the scripted pilot
      P=reports/full-curriculum/policies
      for x in polish_wide_s2 polish_economy_s0 polish_economy_s1 polish_economy_s2 scripted; do
        p="$P/$x.zip"; l="${x%_s*}-s${x##*_s}:curriculum"; [ "$x" = scripted ] && { p=scripted; l=scripted; }
        $UH evaluate --policy "$p" --label "$l" --random-missions long --random-subgoals 12 16 20 --random-n 100 \
          --trials 1 --seed 7000 --max-episode-steps 4000 --workers 2 --no-trajectories --out "$R/range7000-$x" \
          --json > "$R/range7000-$x.json"
      done ;;
    economy-high)  # higher prices on fuel (curriculum/polish_economy_15.toml and _25: -0.15 and -0.25 per kg), each from
                   # polish_wide seed 2 as economy: the range missions and the three presets. Why: at -0.06 the policy
                   # still ran dry on most 20-subgoal missions. The price was chosen on these range missions again
                   # (-0.15; seed 1 shipped since, by validation); range-heldout-high checks it on others. Every seed
                   # trained (~2 min a seed, two side by side) from the file before its commit (cards: 4e82a01; the
                   # file committed at 8891d54 unchanged; seed 0 gave the same tensors from a /tmp copy first), with
                   #   uav-harness train --config curriculum/polish_economy_15.toml \
                   #     --init reports/full-curriculum/policies/polish_wide_s2.zip --run-dir runs/NAME --seed S
      range_presets polish_economy_15_s0 polish_economy_15_s1 polish_economy_15_s2 polish_economy_25_s0 \
        polish_economy_25_s1 polish_economy_25_s2 ;;
    range-heldout-high)  # the range check on other missions (mission seed 7000) for the economy-high seeds
      P=reports/full-curriculum/policies
      for x in polish_economy_15_s0 polish_economy_15_s1 polish_economy_15_s2 polish_economy_25_s0 \
               polish_economy_25_s1 polish_economy_25_s2; do
        $UH evaluate --policy "$P/$x.zip" --label "${x%_s*}-s${x##*_s}:curriculum" --random-missions long \
          --random-subgoals 12 16 20 --random-n 100 --trials 1 --seed 7000 --max-episode-steps 4000 --workers 2 \
          --no-trajectories --out "$R/range7000-$x" --json > "$R/range7000-$x.json"
      done ;;
    jsbsim-range-economy-15)  # polish_economy_15 seed 1 (shipped since) on JSBSim: as jsbsim-range-economy
      $UH evaluate --policy reports/full-curriculum/policies/polish_economy_15_s1.zip \
        --label polish_economy_15-s1:curriculum --random-missions long --random-subgoals 12 16 --random-n 60 --trials 1 \
        --max-episode-steps 4000 --dynamics jsbsim --workers 2 --no-trajectories \
        --out "$R/range-polish_economy_15_s1-jsbsim" --json > "$R/range-polish_economy_15_s1-jsbsim.json" ;;
    jsbsim-range20-economy-15)  # the same at 20 subgoals (the first 60 of those missions; a count's draws do not depend on
                                # the other counts asked for)
      $UH evaluate --policy reports/full-curriculum/policies/polish_economy_15_s1.zip \
        --label polish_economy_15-s1:curriculum --random-missions long --random-subgoals 20 --random-n 60 --trials 1 \
        --max-episode-steps 4000 --dynamics jsbsim --workers 2 --no-trajectories \
        --out "$R/range20-polish_economy_15_s1-jsbsim" --json > "$R/range20-polish_economy_15_s1-jsbsim.json" ;;
    jsbsim-economy-15)  # polish_economy_15 seed 1 (shipped since) on JSBSim, the jsbsim row's missions (~10 min), and the
                        # same 60 per count on the point mass
      P=reports/full-curriculum/policies
      ev jsbsim-polish_economy_15_s1 polish_economy_15-s1:curriculum "$P/polish_economy_15_s1.zip" jsbsim 60
      ev pointmass-polish_economy_15_s1-60 polish_economy_15-s1:curriculum "$P/polish_economy_15_s1.zip" pointmass 60 ;;
    jsbsim-economy)  # polish_economy seed 2 (shipped since) on JSBSim, the jsbsim row's missions (~15-30 min), and the
                     # same 60 per count on the point mass
      P=reports/full-curriculum/policies
      ev jsbsim-polish_economy_s2 polish_economy-s2:curriculum "$P/polish_economy_s2.zip" jsbsim 60
      ev pointmass-polish_economy_s2-60 polish_economy-s2:curriculum "$P/polish_economy_s2.zip" pointmass 60 ;;
    jsbsim-polish)  # seed 2 of those (shipped since, chosen by validation) on JSBSim, the jsbsim row's missions
      ev jsbsim-polish_wide_s2 polish_wide-s2:curriculum reports/full-curriculum/policies/polish_wide_s2.zip jsbsim 60 ;;
    pointmass60-polish)  # the same 60 per count on the point mass for it (a like-for-like gap to jsbsim-polish)
      ev pointmass-polish_wide_s2-60 polish_wide-s2:curriculum reports/full-curriculum/policies/polish_wide_s2.zip pointmass 60 ;;
    explain)  # fuel, time and speed per backend, JSBSim / paper-twin ratios, the scripted pilot's missed altitudes and
              # three ten-subgoal flights' thrust and fuel flow on both backends (~20 s) -> $R/explain.txt
      "${PY:-python}" $B/explain.py "$R" --flights 3 --policy "$SHIPPED" > "$R/explain.txt" ;;
    table)  # success per preset and subgoal count of every results folder, with Wilson intervals, median ground speed
           # and fuel per 100 km -> $R/success.csv
      "${PY:-python}" $B/table.py "$R" --csv "$R/success.csv" ;;
    report)
      # the shipped policy on the same 60 missions per count on both backends (the 200-mission folder holds those 60
      # too: given both, the report would count them twice), and the scripted pilot's 200 per count
      $UH report "$R/pointmass-shipped-60" "$R/jsbsim-shipped" "$R/pointmass-scripted" \
        --out "$B" --title "Beyond the training distribution: longer missions, shorter legs, a wider altitude band" ;;
    *) echo "unknown row $1" >&2; exit 2 ;;
  esac
}
rows=("$@")
[ ${#rows[@]} -gt 0 ] || rows=(pointmass pointmass60 jsbsim lagged seeds wide polish polish-long polish-again range jsbsim-range polish-fuel economy range-heldout jsbsim-range-economy jsbsim-economy economy-high range-heldout-high jsbsim-range-economy-15 jsbsim-range20-economy-15 jsbsim-economy-15 jsbsim-polish pointmass60-polish table explain report)
for r in "${rows[@]}"; do row "$r"; done
