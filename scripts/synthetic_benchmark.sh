#!/usr/bin/env bash
# The synthetic benchmark: every row of the paper's Table 6 comparison, trained in the `small`
# config on CPU, evaluated on held-out motions performed by unseen performers (their body
# shape and their skeletons), on the realistic IMU and 2D detector presets, for several seeds.
#
#   bash scripts/synthetic_benchmark.sh [OUT] [SEED ...]     (OUT defaults to out/benchmark, seeds to 0 1 2)
#
# Per seed K (OUT/seedK, in turn; each resumable, so the seeds can run in parts):
#   0. write the configs of seed K (scripts/benchmark_configs.py: training/benchmark/*.toml with the
#      data seeds shifted by 1000 K and the training seed K) to OUT/seedK/configs
#   1. generate the train, validation and test takes (dataset_train/val/test.toml)
#   2. fit the IMU solve's PCA pose prior on the train takes; solve the IMUs of all takes
#   3. train the stages the rows of training/benchmark/rows.toml name (and their [inputs]), in waves
#      (OUT/seedK/plan.tsv, from scripts/benchmark_configs.py --plan): PVH convnets (2-channel,
#      matte-only, semantic-only), vision LSTM on the 2-channel net, Tri-CPM-LSTM, raw IMU-LSTM,
#      solved IMU-LSTM, dense fusion (a correction of a learnt mix of the streams, and the paper's
#      plain layer); each logs its val MPJPE
#   4. predict every row on the test takes (predict-rows: a take at a time, the numbers of the
#      frame-by-frame `synthcap infer`; one run per stage, its rows of the manifest)
#   5. evaluate all rows: OUT/seedK/eval/table.md (Table 6 layout, per joint, PA-MPJPE), table.csv,
#      per_take.csv, plots/<take>.png (per-frame error), overlays/
# Then OUT/summary.md (and .csv): mean, sd and range over the seeds finished so far
# (scripts/benchmark_summary.py).
# Resumable: generate keeps complete takes, solve-imu keeps files with the same settings, train
# --skip-done skips a stage already at its final step with the same config and upstream
# checkpoints (--fresh-if-changed: one whose config or upstream changed is trained again, so
# are the stages downstream of it; not tracked: regenerated takes, a refitted prior or a new
# solve: delete OUT/seedK/train/<stage> to retrain one by hand), a row's
# predictions file is kept while it is newer than its checkpoint. OUT/seedK/times.tsv logs each step's wall time.
# SYNTHCAP overrides the synthcap command (default .venv/bin/synthcap); PYTHON the interpreter of the
# helper scripts (default .venv/bin/python); TRAIN_THREADS the torch threads of the training steps
# (default 1: on a shared 2-core machine OpenMP spinning costs more than a second thread gains; 2 is
# faster on an idle one); TRAIN_JOBS the stages trained at once (default 2, one per core; each stage's
# output is appended to OUT/seedK/logs/train_<stage>.log); BENCH_TINY=1 the smoke-test variant (2 motions
# per set, 10 frames at 160x90, 2 steps per stage: minutes, numbers meaningless).
set -euo pipefail
cd "$(dirname "$0")/.."
BASE="${1:-out/benchmark}"
shift || true
SEEDS=("$@")
if (( ${#SEEDS[@]} == 0 )); then SEEDS=(0 1 2); fi
SYNTHCAP="${SYNTHCAP:-.venv/bin/synthcap}"
PYTHON="${PYTHON:-.venv/bin/python}"
TRAIN_THREADS="${TRAIN_THREADS:-1}"
TRAIN_JOBS="${TRAIN_JOBS:-2}"
TINY=()
if [[ "${BENCH_TINY:-0}" == 1 ]]; then TINY=(--tiny); fi
export MUJOCO_GL="${MUJOCO_GL:-egl}"

step() {  # step NAME COMMAND...: run COMMAND, append "NAME seconds" to OUT/times.tsv
    local name=$1 start=$SECONDS
    shift
    echo "== $name: $*"
    "$@"
    printf '%s\t%s\t%s\n' "$name" "$((SECONDS - start))" "$(date -u +%FT%TZ)" >> "$OUT/times.tsv"
}

once() {  # once FILE CKPT NAME COMMAND...: the step, unless FILE exists and is newer than CKPT
    local file=$1 ckpt=$2
    shift 2
    if [[ -e "$file" && "$file" -nt "$ckpt" ]]; then echo "== $1: kept $file"; else step "$@"; fi
}

train_stages() {  # train_stages STAGE...: train the stages, TRAIN_JOBS at a time (each its own log)
    local -a pids=() rest
    local stage pid finished
    for stage in "$@"; do
        echo "== train_$stage: log $OUT/logs/train_$stage.log"
        step "train_$stage" env OMP_NUM_THREADS="$TRAIN_THREADS" \
            "$SYNTHCAP" train "$CFG/$stage.toml" --root "$OUT" --skip-done --fresh-if-changed >> "$OUT/logs/train_$stage.log" 2>&1 &
        pids+=($!)
        if (( ${#pids[@]} >= TRAIN_JOBS )); then
            wait -n -p finished "${pids[@]}"  # set -e: a failed stage stops the run
            rest=()
            for pid in "${pids[@]}"; do if [[ $pid != "$finished" ]]; then rest+=("$pid"); fi; done
            pids=("${rest[@]}")
        fi
    done
    for pid in "${pids[@]}"; do wait "$pid"; done
}

plan() {  # plan KIND: the lines of OUT/plan.tsv of KIND (train / predict / evaluate), less the kind
    local line
    while IFS= read -r line; do if [[ $line == "$1"$'\t'* ]]; then echo "${line#*$'\t'}"; fi; done < "$OUT/plan.tsv"
}

run_seed() {  # run_seed K: the whole benchmark of seed K, in OUT=BASE/seedK
    OUT="$BASE/seed$1"
    CFG="$OUT/configs"
    TEST="$OUT/data/test"
    local -a lines fields
    local line
    mkdir -p "$OUT" "$OUT/predictions" "$OUT/logs"
    # the configs of seed K, and what to train, predict and evaluate (training/benchmark/rows.toml)
    "$PYTHON" scripts/benchmark_configs.py --seed "$1" --out "$CFG" "${TINY[@]}" --plan "$OUT" > "$OUT/plan.tsv"
    step generate_train "$SYNTHCAP" generate "$CFG/dataset_train.toml" --out "$OUT/data/train" --workers 2
    step generate_val "$SYNTHCAP" generate "$CFG/dataset_val.toml" --out "$OUT/data/val" --workers 2
    step generate_test "$SYNTHCAP" generate "$CFG/dataset_test.toml" --out "$TEST" --workers 2

    step fit_prior "$SYNTHCAP" fit-prior "$OUT/data/train" --out "$OUT/solve/prior.npz"
    step solve_train "$SYNTHCAP" solve-imu "$OUT/data/train" --out "$OUT/solve/solved" --prior "$OUT/solve/prior.npz"
    step solve_val "$SYNTHCAP" solve-imu "$OUT/data/val" --out "$OUT/solve/solved" --prior "$OUT/solve/prior.npz"
    step solve_test "$SYNTHCAP" solve-imu "$TEST" --out "$OUT/solve/solved" --prior "$OUT/solve/prior.npz"

    # in waves: a stage after the stages its [inputs] read (the vision LSTM after the 2-channel convnet, ...)
    mapfile -t lines < <(plan train)
    for line in "${lines[@]}"; do IFS=$'\t' read -r -a fields <<< "$line"; train_stages "${fields[@]}"; done

    # one predict-rows per stage (STAGE CHECKPOINT OUT LAST ROW...), kept while LAST is newer than CHECKPOINT
    mapfile -t lines < <(plan predict)
    for line in "${lines[@]}"; do
        IFS=$'\t' read -r -a fields <<< "$line"
        once "${fields[3]}" "${fields[1]}" "predict_${fields[0]}" \
            "$SYNTHCAP" predict-rows "$TEST" --checkpoint "${fields[1]}" --out "${fields[2]}" --rows "${fields[@]:4}"
    done

    IFS=$'\t' read -r -a fields <<< "$(plan evaluate)"
    step evaluate "$SYNTHCAP" evaluate "$TEST" --out "$OUT/eval" "${fields[@]}"

    echo "== seed $1: wall time per step (s), this run and earlier ones: $OUT/times.tsv"
    cat "$OUT/times.tsv"
}

started=$SECONDS
tables=()
for seed in "${SEEDS[@]}"; do
    run_seed "$seed"
done
for table in "$BASE"/seed*/eval/table.csv; do if [[ -e "$table" ]]; then tables+=("$table"); fi; done
"$PYTHON" scripts/benchmark_summary.py "${tables[@]}" --out "$BASE/summary.md"
echo "== this run: $((SECONDS - started)) s; per seed: $BASE/seed*/eval/table.md; over the seeds: $BASE/summary.md"
