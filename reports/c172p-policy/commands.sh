#!/usr/bin/env bash
# The commands that produced reports/c172p-policy/ (issue 11 item 6: a second airframe, flown by a policy).
# The policy: `uav-harness bench learn --config curriculum/c172p_full.toml --seed 0 --out runs/c172p_full_s0 --json`
#   (the full curriculum, every drawn mission scaled to the c172p by aircraft/c172p.toml [missions];
#   wall-clock and steps in results/bench_learn_c172p_full_s0.json), its final_policy.zip and card copied
#   to policies/c172p_full_s0.{zip,card.json}. Its card names the aircraft, so `evaluate` flies the c172p
#   and scales every scenario and random mission by the same table.
# Seed 1: the same command with --seed 1 --out runs/c172p_full_s1 (stopped once at ~860 s and continued with
#   `uav-harness train --resume runs/c172p_full_s1`), policies/c172p_full_s1.{zip,card.json}; its rows: SEED=1.
# Usage: [SEED=1] bash reports/c172p-policy/commands.sh [ROW ...]   (default: every row below)
set -euo pipefail
R=reports/c172p-policy
O=$R/results
UH="${UH:-uav-harness}"
S="${SEED:-0}"                       # SEED=1 bash ... evaluates the second seed's policy
P=$R/policies/c172p_full_s$S.zip
L=c172p-s$S:curriculum
ev() {  # out [evaluate flags...]: one evaluation folder + its JSON summary
  local out=$1; shift
  $UH evaluate --policy "$P" --label "$L" --no-trajectories --out "$O/$out" --json "$@" > "$O/$out.json"
}
row() {
  case "$1" in
    pm)      ev pm-c172p-s$S --scenarios scenario1 scenario2 scenario2_gentle --trials 100 ;;
    pm-hard) ev pm-c172p-s$S-hard --random-missions hard --random-n 300 --trials 1 ;;
    jsbsim)  ev jsb-c172p-s$S --scenarios scenario1 scenario2 --trials "${JSBSIM_TRIALS:-25}" --dynamics jsbsim --workers 2 ;;
    jsbsim-hard)  # the first N of the same hard missions per count (the draw is seeded: a prefix of the point mass's 300)
      ev jsb-c172p-s$S-hard --random-missions hard --random-n "${JSBSIM_HARD_N:-60}" --trials 1 --dynamics jsbsim --workers 2 ;;
    scripted)  # the scripted pilot on the same scaled missions (is the airframe able to fly them?)
      $UH evaluate --policy scripted --aircraft c172p --scenarios scenario1 scenario2 scenario2_gentle --trials 100 \
        --no-trajectories --out "$O/pm-scripted" --json > "$O/pm-scripted.json"
      $UH evaluate --policy scripted --aircraft c172p --random-missions hard --random-n 300 --trials 1 \
        --no-trajectories --out "$O/pm-scripted-hard" --json > "$O/pm-scripted-hard.json" ;;
    finetune)  # issue 11 item 7: fine-tune the policy on JSBSim c172p, 3 chunks of 1e5 JSBSim steps, evaluating both
      # backends before and after each chunk (scenario 2 x 10 trials + 12 hard missions a count) -> finetune/gap.{csv,png}
      $UH finetune-gap --init "$P" --config curriculum/finetune_c172p.toml --out "$R/finetune${SEED:+-s$S}" --chunks 3 \
        --chunk-steps 100000 --scenarios scenario2 --trials 10 --random-missions hard --random-n 12 ;;
    finetune-paper-stage)  # the same, one chunk, on the paper's last stage (curriculum/finetune.toml on the c172p):
      # why fine-tuning trains the policy's own stage (docs/assumptions.md) -> finetune-paper-stage/gap.{csv,png}
      local cfg; cfg=$(mktemp --suffix=.toml)
      printf 'extends = "%s"\nname = "finetune_c172p_paper_stage"\n[env]\naircraft = "c172p"\n' "$PWD/curriculum/finetune.toml" > "$cfg"
      $UH finetune-gap --init "$P" --config "$cfg" --out $R/finetune-paper-stage --chunks 1 \
        --chunk-steps 100000 --scenarios scenario2 --trials 10 --random-missions hard --random-n 12; rm -f "$cfg" ;;
    report)  # the learning-curve page needs the training run folder (runs/c172p_full_s0); without it the report skips it
      local run=(); [ -d runs/c172p_full_s0 ] && run=(--run runs/c172p_full_s0)
      local f=(); for d in "$O"/pm-c172p-s* "$O"/jsb-c172p-s*; do [ -d "$d" ] && f+=("$d"); done
      $UH report "${f[@]}" "$O/pm-scripted" "$O/pm-scripted-hard" \
        "${run[@]}" --out $R \
        --title "The c172p (second airframe): a full-curriculum policy on its scaled missions, both backends" ;;
    *) echo "unknown row $1" >&2; exit 2 ;;
  esac
}
rows=("$@")
[ ${#rows[@]} -gt 0 ] || rows=(pm pm-hard scripted jsbsim jsbsim-hard report)
mkdir -p $O
for r in "${rows[@]}"; do row "$r"; done
