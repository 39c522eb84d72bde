#!/usr/bin/env bash
# The commands behind the README's Performance rows that had no committed output (audit of the README's figures):
# each writes one JSON file under reports/performance/results/. Run on an otherwise idle machine, one row at a time.
# Usage: bash reports/performance/commands.sh [ROW ...]   (default: env train learn evaluate)
set -euo pipefail
O=reports/performance/results
UH="${UH:-uav-harness}"
mkdir -p "$O"
timed() {  # out.json command...: run the command, then write {"command", "wall_s", "rc", "commit", "utc"} to out.json
  local out=$1; shift
  local t0 t1 rc=0
  t0=$(date +%s.%N); "$@" > /dev/null || rc=$?; t1=$(date +%s.%N)
  printf '{"command": "%s", "wall_s": %.1f, "rc": %d, "commit": "%s", "utc": "%s"}\n' "$*" \
    "$(awk -v a="$t0" -v b="$t1" 'BEGIN {print b - a}')" "$rc" "$(git rev-parse --short HEAD)" "$(date -u +%FT%TZ)" > "$out"
  cat "$out"; return $rc
}
row() {
  case "$1" in
    env)       # single env and the batched VecEnv at N = 1, 256, 4096 (random actions, auto-resets included); three
               # runs, since this 2-core host's rates vary by up to 2x between runs
      rm -f "$O/bench_env.json"
      for i in 1 2 3; do $UH bench env --json > "$O/bench_env_$i.json"; done ;;
    train)     # the trainer (PPO+RND+SIL, curriculum/paper.toml) against plain SB3 on the same batched env
      $UH bench train --json > "$O/bench_train.json" ;;
    components-t2)  # the shipped config at 2 threads against plain PPO, with the RND / SIL split (issue 12), 15 s each
      $UH bench train --config curriculum/full_margin_fpa_t2.toml --seconds 15 --components --json \
        > "$O/bench_train_components_t2_$(git rev-parse --short HEAD).json" ;;
    components-t2-rtanh-runs|components-t2-icdf-runs|components-t2-fast-runs)  # components-t2-runs and
      # components-{rtanh,icdf,fast}-runs in turns
      # (RUNS pairs, default 3): the host drifts over minutes, so a comparison of the two wants them interleaved
      local v=${1#components-t2-}; v=${v%-runs}
      mkdir -p "$O/components-t2" "$O/components-$v"
      for i in $(seq 1 "${RUNS:-3}"); do
        for c in t2 "$v"; do
          local f=curriculum/full_margin_fpa_t2.toml; [ "$c" = t2 ] || f=curriculum/full_margin_fpa_t2_$c.toml
          $UH bench train --config "$f" --seconds 15 --components --json \
            > "$O/components-$c/$(git rev-parse --short HEAD)_run$i.json"
        done
      done ;;
    components-t2-runs)  # components-t2 N times (RUNS, default 3) into results/components-t2/COMMIT_runK.json: this
                         # host's ratio spreads by +-6 % between runs of the same code, so compare medians
      mkdir -p "$O/components-t2"
      for i in $(seq 1 "${RUNS:-3}"); do
        $UH bench train --config curriculum/full_margin_fpa_t2.toml --seconds 15 --components --json \
          > "$O/components-t2/$(git rev-parse --short HEAD)_run$i.json"
      done ;;
    components-fastnum-runs|components-fastcat-runs|components-rtanh-runs|components-icdf-runs|components-fast-runs)
      # the same for curriculum/full_margin_fpa_t2_{fastnum,fastcat,rtanh,icdf,fast}.toml (both fast forms / the
      # log-softmax categorical only / the rational tanh / inverse-CDF sampling / cheap RND and SIL; plain PPO gets the
      # tanh module of fastnum and rtanh too, and keeps SB3's categorical and sampling), into results/components-*/
      local d=${1%-runs}; mkdir -p "$O/$d"
      for i in $(seq 1 "${RUNS:-3}"); do
        $UH bench train --config "curriculum/full_margin_fpa_t2_${d#components-}.toml" --seconds 15 --components --json \
          > "$O/$d/$(git rev-parse --short HEAD)_run$i.json"
      done ;;
    components-t2-summary|components-fastnum-summary|components-fastcat-summary|components-rtanh-summary\
    |components-icdf-summary|components-fast-summary)  # per commit: the ratio of each
      # run of components-*-runs and their median (contended runs, named *_contended.json, are listed but left out of the median)
      local d=${1%-summary}
      "${PY:-python}" - "$O/$d" <<'PYEOF'
import json, pathlib, statistics, sys
runs = {}
for f in sorted(pathlib.Path(sys.argv[1]).glob("*_run*.json")):
    if not f.stat().st_size:  # a run still writing
        continue
    r = json.loads(f.read_text())
    runs.setdefault(f.name.split("_")[0], []).append((f.stem, r["harness_at_config_threads_vs_best_plain_ppo"],
                                                      r["harness_t2"]["cpu_per_wall"]))
for commit, rows in runs.items():
    kept = [x for name, x, _ in rows if not name.endswith("_contended")]
    print(f"{commit}: median {statistics.median(kept):.3f} of {len(kept)} runs; "
          + ", ".join(f"{x:.3f}{' (contended, cpu/wall %.2f)' % c if n.endswith('_contended') else ''}"
                      for n, x, c in rows))
PYEOF
      ;;
    t2-s0-identity)  # the shipped config at 2 threads, seed 0, trained again at this commit: its wall-clock to the end
      # (results/bench_learn_t2_s0_COMMIT.json) and its tensors against the committed policy (a speed-up that changes
      # no bit leaves them equal)
      local c; c=$(git rev-parse --short HEAD)
      rm -rf "runs/identity_t2_s0_$c"
      $UH bench learn --config curriculum/full_margin_fpa_t2.toml --seed 0 --out "runs/identity_t2_s0_$c" --json \
        > "$O/bench_learn_t2_s0_$c.json"
      "${PY:-python}" reports/same_tensors.py "runs/identity_t2_s0_$c/final_policy.zip" \
        reports/full-curriculum/policies/margin_fpa_t2_s0.zip ;;
    update-parts-store)  # update_parts.py from the shipped config's 2-thread seed 0 on the last stage (its sil_store_ms:
      # the SIL bookkeeping of a rollout with ~98k pending rows), RUNS times, into results/update-parts/COMMIT_store_runK.json
      mkdir -p "$O/update-parts"
      for i in $(seq 1 "${RUNS:-2}"); do
        "${PY:-python}" reports/performance/update_parts.py --init reports/full-curriculum/policies/margin_fpa_t2_s0.zip \
          --stage stage2_step3 --json > "$O/update-parts/$(git rev-parse --short HEAD)_store_run$i.json"
      done ;;
    arithmetic)  # every committed components run beside its arithmetic ceiling (arithmetic.py; no timing of its own)
      "${PY:-python}" reports/performance/arithmetic.py "$O"/components-{t2,fast,rtanh,icdf,fastnum,fastcat} \
        --csv "$O/arithmetic.csv" > "$O/arithmetic.md"
      tail -n 8 "$O/arithmetic.md" ;;
    update-parts)  # direct timing of the parts of one trainer update (update_parts.py), RUNS times (default 3)
      mkdir -p "$O/update-parts"
      for i in $(seq 1 "${RUNS:-3}"); do
        "${PY:-python}" reports/performance/update_parts.py --json \
          > "$O/update-parts/$(git rev-parse --short HEAD)_run$i.json"
      done ;;
    update-parts-late)  # the same, late in training: from the shipped config's 2-thread seed 0 on the last stage, torch's
      # categorical and the log-softmax one (fastcat) in turns, RUNS times, into results/update-parts/COMMIT_late_*.json
      mkdir -p "$O/update-parts"
      for i in $(seq 1 "${RUNS:-3}"); do
        for c in t2 t2_fastcat; do
          "${PY:-python}" reports/performance/update_parts.py --config "curriculum/full_margin_fpa_${c}.toml" \
            --init reports/full-curriculum/policies/margin_fpa_t2_s0.zip --stage stage2_step3 --json \
            > "$O/update-parts/$(git rev-parse --short HEAD)_late_${c#t2_}_run$i.json"
        done
      done ;;
    learn)     # stage 1 of the paper curriculum to 95 % success: wall-clock, steps, episodes
      $UH bench learn --json > "$O/bench_learn.json" ;;
    evaluate)  # the whole `evaluate` command with the shipped policy: 100 trials x its 11 default cases, point mass
      local t; t=$(mktemp -d)
      timed "$O/evaluate_shipped_100.json" $UH evaluate --policy shipped --trials 100 --out "$t/e"; rm -rf "$t" ;;
    reproduce) # the whole paper-budget reproduction (baseline + curriculum + every evaluation and the report), ~15 min
      local t; t=$(mktemp -d)
      timed "$O/reproduce_paper_1seed.json" $UH reproduce --budget paper --seeds 1 --trials 100 \
        --runs-dir "$t/runs" --out "$t/report"
      # the training cards (train_wall_s of each part) and the Table 1 the run drew, beside the committed one
      cp "$t/runs/paper/baseline_s0/final_policy.card.json" "$O/reproduce_paper_1seed_baseline.card.json"
      cp "$t/runs/paper/curriculum_s0/final_policy.card.json" "$O/reproduce_paper_1seed_curriculum.card.json"
      cp "$t/report/01_table1.csv" "$O/reproduce_paper_1seed_table1.csv"
      rm -rf "$t" ;;
    *) echo "unknown row $1" >&2; exit 2 ;;
  esac
}
rows=("$@")
[ ${#rows[@]} -gt 0 ] || rows=(env train learn evaluate)
for r in "${rows[@]}"; do row "$r"; done
