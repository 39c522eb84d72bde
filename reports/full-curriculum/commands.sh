#!/usr/bin/env bash
# The commands that produced reports/full-curriculum/ (issue 9), run from the repo root.
# Training (one run per seed; wall-clock in each run's final_policy.card.json, `train_wall_s`;
# results of earlier full.toml variants: results/variants/README.md):
#   uav-harness train --config curriculum/full.toml --run-dir runs/full_s$S --seed $S            # S = 0 1 2
# (seed 1, retrained with the 15k last-stage cap: `uav-harness bench learn --config curriculum/full.toml --seed 1
#  --out runs/full_s1 --json`, the same training; its 30k-cap results: results/variants/5c5ee09-cap30k/)
#   uav-harness train --config curriculum/paper_ecv.toml --run-dir runs/paper_ecv_s0 --seed 0    # paper-faithful
# runs/paper_full_s0 holds the policy shipped before issue 9 (curriculum/paper.toml with the `full`
# observation, `reproduce --budget paper` seed 0); runs/full_nofence_s$S are full.toml seeds 0, 1
# trained with the `extended` observation (no wall distances) at commit d1f8379.
#   uav-harness bench learn --config curriculum/full_margin.toml --seed $S --out runs/margin_s$S --json   # S = 0 1 2
# trained the training-margin variant (commit 1a00854; its policies are committed under policies/margin_s$S.zip,
# the policy shipped before it, full.toml seed 0, under policies/full_s0.zip); the 30 m/s screen, seeds 0 and 2:
#   uav-harness bench learn --config curriculum/full_margin30.toml --seed $S --out runs/margin30_s$S --json
# and the RND predictor in one PPO epoch (issue 12), seeds 0 and 1:
#   uav-harness bench learn --config curriculum/full_margin_rnd1.toml --seed $S --out runs/mrnd1_s$S --json
# and the shipped config at 2 torch threads, one seed at a time on the idle 2-core machine (issue 12), S = 0 1 2:
#   NUMBA_NUM_THREADS=2 uav-harness bench learn --config curriculum/full_margin_t2.toml --seed $S --out runs/mt2_s$S --json
# and full_margin.toml with a flight-path margin as well (commit dbb2482), S = 0 1 2:
#   uav-harness bench learn --config curriculum/full_margin_fpa.toml --seed $S --out runs/fpa_s$S --json
# and the shipped config with RND and SIL made cheap (issue 12, commit 8d00924), S = 0 1 2:
#   uav-harness bench learn --config curriculum/full_margin_fast.toml --seed $S --out runs/fast_s$S --json
# and the shipped config at 2 torch threads, one seed at a time on the idle 2-core machine (issue 12, commit dd7515c),
# S = 0 1 2:
#   uav-harness bench learn --config curriculum/full_margin_fpa_t2.toml --seed $S --out runs/fpa_t2_s$S --json
# and that config with a wider stage 2 (legs 8-45 km, goals 1.5-11.5 km; commit 940ed8d), S = 0 1 2:
#   uav-harness bench learn --config curriculum/full_margin_wide_t2.toml --seed $S --out runs/wide_t2_s$S --json
# and the lean RND + SIL at 2 threads (5 SIL steps, predictor on 1/8 of each minibatch; commit 0700b0a), S = 0 1 2:
#   uav-harness bench learn --config curriculum/full_margin_lean_t2.toml --seed $S --out runs/lean_t2_s$S --json
# and the shipped policy (margin_fpa_s0.zip) fine-tuned on wider missions (curriculum/polish_wide.toml, config committed
# at 0866cf8; seeds trained at 295fe22 from a copy with the same settings), S = 0 1 2:
#   uav-harness train --config curriculum/polish_wide.toml --init reports/full-curriculum/policies/margin_fpa_s0.zip \
#     --run-dir runs/pw_s$S --seed $S
# and the shipped polish_wide seed 2 fine-tuned again with a price on fuel (curriculum/polish_economy.toml, committed at
# 7da669e), S = 0 1 2:
#   uav-harness train --config curriculum/polish_economy.toml --init reports/full-curriculum/policies/polish_wide_s2.zip \
#     --run-dir runs/econ_sS --seed S
# and the same at higher prices (curriculum/polish_economy_15.toml and _25.toml, committed unchanged at 8891d54 after
# every seed was trained from it: the cards' 4e82a01), S = 0 1 2:
#   uav-harness train --config curriculum/polish_economy_15.toml --init reports/full-curriculum/policies/polish_wide_s2.zip \
#     --run-dir runs/econ15_sS --seed S
# and the shipped config at 2 threads with both fast forms (numpy tanh, log-softmax categorical; commit c0c6e9c, where
# the config set `fast_numerics = true`, both forms, now `fast_tanh` and `fast_categorical`), one seed at a time on the
# idle machine, in turns with full_margin_fpa_t2 (results/fastnum/: speed only, the policies not evaluated), S = 0 1 2:
#   uav-harness bench learn --config curriculum/full_margin_fpa_t2_fastnum.toml --seed $S --out runs/fastnum_s$S --json
# and the shipped config at 2 threads with the rational tanh (commit db7b8ed, from a `git archive` of it), one seed at
# a time on the idle machine, in turns with full_margin_fpa_t2 (results/rtanh/; its policies committed as
# policies/margin_fpa_t2_rtanh_sN.zip and evaluated by the margin_fpa_t2_rtanh-sN rows), S = 2 0 1:
#   uav-harness bench learn --config curriculum/full_margin_fpa_t2_rtanh.toml --seed $S --out runs/rtanh_s$S --json
# and with inverse-CDF sampling in the rollouts (commit 6b7e261, from a `git archive` of it, one seed at a time on the
# idle machine, not in turns; results/icdf/, policies/margin_fpa_t2_icdf_sN.zip, rows margin_fpa_t2_icdf-sN), S = 2 0 1:
#   uav-harness bench learn --config curriculum/full_margin_fpa_t2_icdf.toml --seed $S --out runs/icdf_s$S --json
# and five more seeds of the shipped config at 2 threads, then seeds 0-2 again, one at a time on the idle machine of the
# 2026-12-24/25 night session (commit b2546bf, from a `git archive` of it; results/t2-seeds/, with a README; policies
# committed as policies/margin_fpa_t2_sN.zip, rows margin_fpa_t2-s3 ... -s7, table: row t2-seeds), S = 3 4 5 6 7 0 1 2:
#   uav-harness bench learn --config curriculum/full_margin_fpa_t2.toml --seed $S --out runs/fpa_t2_s$S --json
# and that config with cheap RND and SIL (4 SIL steps, the predictor on 1/16 of each minibatch; commit 997a7b9, from a
# clone of it), eight seeds one at a time on the same idle machine right after them (results/t2-fast-seeds/, with a
# README; policies/margin_fpa_t2_fast_sN.zip, rows margin_fpa_t2_fast-sN, table: row t2-fast-seeds), S = 0 ... 7:
#   uav-harness bench learn --config curriculum/full_margin_fpa_t2_fast.toml --seed $S --out runs/fast_t2_s$S --json
# Usage: bash reports/full-curriculum/commands.sh [LABEL ...]   (default: every row below)
set -euo pipefail
OUT=reports/full-curriculum/results
UH="${UH:-uav-harness}"
mkdir -p "$OUT"

scen() {  # label policy: Table 1 missions, 100 trials per case
  $UH evaluate --policy "$2" --label "$1" --scenarios scenario1 scenario2 scenario2_gentle --trials 100 \
    --no-trajectories --out "$OUT/${1%%:*}" --json > "$OUT/${1%%:*}.json"
}
hard() {  # label policy: the `hard` random preset, 300 missions per subgoal count 1-5, one trial each
  $UH evaluate --policy "$2" --label "$1" --random-missions hard --random-n 300 --trials 1 \
    --out "$OUT/${1%%:*}-hard" --json > "$OUT/${1%%:*}-hard.json"
}
validation() {  # label policy: 100 other `hard` missions per count (seed 5000), used to choose the shipped seed
  $UH evaluate --policy "$2" --label "$1" --random-missions hard --random-n 100 --trials 1 --seed 5000 \
    --out "$OUT/validation/${1%%:*}" --json > "$OUT/validation/${1%%:*}.json"
}

seed_evals() {  # folder label policy: the three evaluations above of one seed's policy into folder
  local OUT=$1; mkdir -p "$OUT/validation"; scen "$2" "$3"; hard "$2" "$3"; validation "$2" "$3"
}
# results folder of each training-margin config's seeds (the commit its runs were trained at)
declare -A MARGIN_VARIANTS=([margin]=1a00854-margin [margin30]=1a00854-margin30 [margin_rnd1]=1e96ad0-margin-rnd1
  [margin_t2]=98abed3-margin-t2 [margin_fpa]=dbb2482-margin-fpa [margin_fast]=8d00924-margin-fast
  [margin_fpa_t2]=dd7515c-margin-fpa-t2 [margin_wide_t2]=940ed8d-margin-wide-t2
  [margin_fpa_t2_rtanh]=db7b8ed-margin-fpa-t2-rtanh [margin_fpa_t2_icdf]=6b7e261-margin-fpa-t2-icdf
  [margin_fpa_t2_fast]=997a7b9-margin-fpa-t2-fast
  [margin_lean_t2]=0700b0a-margin-lean-t2 [polish_wide]=0866cf8-polish-wide
  [polish_economy]=7da669e-polish-economy [polish_economy_15]=8891d54-polish-economy-15
  [polish_economy_25]=8891d54-polish-economy-25)

retrain() {  # config init seed run policy card: train `run` (unless it is there) and compare its tensors with `policy`
  [ -f "$4/final_policy.zip" ] || $UH train --config "$1" --init "$2" --run-dir "$4" --seed "$3" --no-progress
  "${PY:-python}" reports/same_tensors.py "$4/final_policy.zip" "$5"
  cp "$4/final_policy.card.json" "$6"
}

row() {
  case "$1" in
    full-s0|full-s1|full-s2) seed_evals "$OUT" "$1:curriculum" "runs/full_s${1#full-s}/final_policy.zip" ;;
    polish-s0|polish-s1|polish-s2)  # curriculum/full_polish.toml seeds (runs/polish_full_sN) -> variants/4193b6a-polish/
      s=${1#polish-s}; seed_evals "$OUT/variants/4193b6a-polish" "full-s$s:curriculum" "runs/polish_full_s$s/final_policy.zip" ;;
    prepolish-s0|prepolish-s1|prepolish-s2)  # the same runs' policies at the end of stage2_step3, before the polish stage
      # (= full.toml trained on this host) -> variants/4193b6a-prepolish/: a paired before/after comparison per seed
      s=${1#prepolish-s}
      seed_evals "$OUT/variants/4193b6a-prepolish" "full-s$s:curriculum" "runs/polish_full_s$s/policies/stage2_step3.zip" ;;
    margin-s0|margin-s1|margin-s2|margin30-s0|margin30-s2|margin_rnd1-s0|margin_rnd1-s1|margin_t2-s0|margin_t2-s1|margin_t2-s2|margin_fpa-s0|margin_fpa-s1|margin_fpa-s2|margin_fast-s0|margin_fast-s1|margin_fast-s2\
    |margin_fpa_t2-s0|margin_fpa_t2-s1|margin_fpa_t2-s2|margin_wide_t2-s0|margin_wide_t2-s1|margin_wide_t2-s2\
    |margin_fpa_t2_rtanh-s0|margin_fpa_t2_rtanh-s1|margin_fpa_t2_rtanh-s2|margin_fpa_t2_icdf-s0|margin_fpa_t2_icdf-s1\
    |margin_fpa_t2_icdf-s2|margin_fpa_t2_fast-s[0-7]\
    |margin_lean_t2-s0|margin_lean_t2-s1|margin_lean_t2-s2|polish_wide-s0|polish_wide-s1|polish_wide-s2\
    |polish_economy-s0|polish_economy-s1|polish_economy-s2|polish_economy_15-s0|polish_economy_15-s1|polish_economy_15-s2\
    |polish_economy_25-s0|polish_economy_25-s1|polish_economy_25-s2)
      # the training-margin configs (curriculum/full_NAME.toml; policies committed as policies/NAME_sN.zip)
      n=${1%-s*}; seed_evals "$OUT/variants/${MARGIN_VARIANTS[$n]}" "$1:curriculum" "reports/full-curriculum/policies/${n}_s${1##*-s}.zip" ;;
    margin_fpa_t2-s3|margin_fpa_t2-s4|margin_fpa_t2-s5|margin_fpa_t2-s6|margin_fpa_t2-s7)
      # the shipped config's 2-thread seeds 3-7, trained at b2546bf (seeds 0-2 above: at dd7515c)
      seed_evals "$OUT/variants/b2546bf-margin-fpa-t2" "$1:curriculum" "reports/full-curriculum/policies/margin_fpa_t2_s${1##*-s}.zip" ;;
    t2-seeds)  # per run: wall-clock and steps to the end, the last gate met or not; per config: min / median / max
      "${PY:-python}" reports/full-curriculum/learn_table.py "$OUT/t2-seeds" --csv "$OUT/t2-seeds/learn_table.csv" \
        > "$OUT/t2-seeds/learn_table.md" ;;
    t2-fast-seeds)  # the same for the cheap-RND-and-SIL seeds, beside the full-share seeds of t2-seeds
      "${PY:-python}" reports/full-curriculum/learn_table.py "$OUT/t2-fast-seeds" "$OUT/t2-seeds" \
        --csv "$OUT/t2-fast-seeds/learn_table.csv" > "$OUT/t2-fast-seeds/learn_table.md" ;;
    scripted) scen scripted scripted; hard scripted scripted ;;
    paper-full-s0) scen "$1:curriculum" runs/paper_full_s0/final_policy.zip
                   hard "$1:curriculum" runs/paper_full_s0/final_policy.zip ;;
    paper-ecv-s0) scen "$1:curriculum" runs/paper_ecv_s0/final_policy.zip
                  hard "$1:curriculum" runs/paper_ecv_s0/final_policy.zip ;;
    full-nofence-s0|full-nofence-s1)
      hard "$1:curriculum" "runs/full_nofence_s${1#full-nofence-s}/final_policy.zip" ;;
    stalls)  # how the shipped seeds stall on scenario 2 (trajectories kept in a temporary folder) -> $OUT/stalls.csv
      t=$(mktemp -d); d=()
      for S in 0 1 2; do
        $UH evaluate --policy "runs/full_s$S/final_policy.zip" --label "full-s$S:curriculum" --scenarios scenario2 \
          --trials 100 --out "$t/s$S" > /dev/null 2>&1; d+=("$t/s$S")
      done
      "${PY:-python}" reports/full-curriculum/stalls.py "${d[@]}" --csv "$OUT/stalls.csv"; rm -rf "$t" ;;
    climbs)  # peak |flight-path angle| of successful Table 1 trials: the policy the 45-deg training ceiling was
             # chosen against (full_margin.toml seed 2) and the one trained with it (shipped) -> $OUT/climbs.csv
      t=$(mktemp -d)
      $UH evaluate --policy reports/full-curriculum/policies/margin_s2.zip --label margin-s2:curriculum \
        --scenarios scenario1 scenario2 --trials 100 --out "$t/margin" > /dev/null 2>&1
      $UH evaluate --policy reports/full-curriculum/policies/margin_fpa_s0.zip --label margin_fpa-s0:curriculum \
        --scenarios scenario1 scenario2 --trials 100 --out "$t/fpa" > /dev/null 2>&1
      "${PY:-python}" reports/full-curriculum/climbs.py "$t/margin" "$t/fpa" --csv "$OUT/climbs.csv"; rm -rf "$t" ;;
    variants)  # per seed: Table 1 columns, hard per count, validation, stalls, hard failures on turns > 150 deg
      "${PY:-python}" reports/full-curriculum/variants.py "$OUT" "$OUT"/variants/*/ --csv "$OUT/variants.csv" ;;
    report)  # the committed report: polish_economy_15.toml's seeds (seed 1 shipped), polish_economy.toml seed 2 (shipped
             # before), the policy both were fine-tuned from (polish_wide.toml seed 2, shipped before that) and its start
             # (full_margin_fpa.toml seed 0), the references and the scripted pilot; learning curve of the shipped seed's
             # run from the committed config (runs/econ15_s1: the `uav-harness train` line at the top, the same tensors
             # as the shipped file)
      f=(); v=$OUT/variants/${MARGIN_VARIANTS[polish_economy_15]}
      for x in polish_economy_15-s0 polish_economy_15-s1 polish_economy_15-s2; do f+=("$v/$x" "$v/$x-hard"); done
      v=$OUT/variants/${MARGIN_VARIANTS[polish_economy]}; f+=("$v/polish_economy-s2" "$v/polish_economy-s2-hard")
      v=$OUT/variants/${MARGIN_VARIANTS[polish_wide]}; f+=("$v/polish_wide-s2" "$v/polish_wide-s2-hard")
      v=$OUT/variants/${MARGIN_VARIANTS[margin_fpa]}; f+=("$v/margin_fpa-s0" "$v/margin_fpa-s0-hard")
      for x in scripted paper-full-s0 paper-ecv-s0; do f+=("$OUT/$x" "$OUT/$x-hard"); done
      $UH report "${f[@]}" --run runs/econ15_s1 --out reports/full-curriculum \
        --title "Full curriculum (issue 9): redrawn scenario 2 and hard random missions" ;;
    ship)  # the shipped policy: polish_economy_15.toml seed 1 (validation 499 / 500 / 499 of 500 for seeds 0 / 1 / 2),
           # polish_wide.toml seed 2 (policies/polish_wide_s2.zip) fine-tuned with -0.15 reward per kg of fuel: it flies
           # 20 subgoals at 60-83 % where polish_economy.toml (-0.06; its seed 2, policies/polish_economy_s2.zip, shipped
           # before it and chosen the same way: 498 / 498 / 499) made 17-37 (README, beyond-training). polish_wide seed 2
           # (shipped before that: 499 / 499 / 500) was full_margin_fpa.toml seed 0 fine-tuned (policies/margin_fpa_s0.zip,
           # shipped before it: 498 / 498 / 494); before that full_margin.toml seed 2 (policies/margin_s2.zip, 495 / 493 /
           # 499) and full.toml seed 0 (policies/full_s0.zip)
      v=$OUT/variants/${MARGIN_VARIANTS[polish_economy_15]}
      "${PY:-python}" -m harness.commands.ship reports/full-curriculum/policies/polish_economy_15_s1.zip "$v/polish_economy_15-s1" ;;
    polish_wide-retrain-s2)  # polish_wide seed 2 (shipped 4ef766c-7da669e) trained again from the committed config (~2 min
                             # alone at 1 thread): the same tensors as policies/polish_wide_s2.zip? -> variants/.../retrain_s2.card.json
      retrain curriculum/polish_wide.toml reports/full-curriculum/policies/margin_fpa_s0.zip 2 runs/pw_retrain_s2 \
        reports/full-curriculum/policies/polish_wide_s2.zip "$OUT/variants/${MARGIN_VARIANTS[polish_wide]}/retrain_s2.card.json" ;;
    polish_economy_15-retrain-s1)  # the shipped policy (polish_economy_15 seed 1) trained again from the committed config,
                                   # into the run the report's learning curve reads (kept if it is there)
      retrain curriculum/polish_economy_15.toml reports/full-curriculum/policies/polish_wide_s2.zip 1 runs/econ15_s1 \
        reports/full-curriculum/policies/polish_economy_15_s1.zip \
        "$OUT/variants/${MARGIN_VARIANTS[polish_economy_15]}/retrain_s1.card.json" ;;
    *) echo "unknown row $1" >&2; exit 2 ;;
  esac
}

rows=("$@")
[ ${#rows[@]} -gt 0 ] || rows=(full-s0 full-s1 full-s2 scripted paper-full-s0 paper-ecv-s0 full-nofence-s0 full-nofence-s1 report)
for r in "${rows[@]}"; do row "$r"; done
