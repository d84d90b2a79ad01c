# Sourced by the reports' collect.sh: which evaluations exist, their paired differences, and what a report keeps of
# the evaluations and online runs it cites. Run from the repository root.
#   have BASE NAME...              BASE/NAME for each NAME with BASE/NAME/metrics.json
#   pair LABEL A B                 "- LABEL: " and docs/results/online96/paired.py's line for A against B (evaluation
#                                  folders, or comma lists of them); nothing when one is empty or has no metrics.json
#   keep_metrics D BASE [NAME...]  BASE/NAME/metrics.json -> D/metrics/NAME/; without NAMEs, every NAME one or two
#                                  folders deep under BASE that has one (pooled/sac, curve/epi_s0_000500, ...)
#   keep_runs D BASE NAME...       BASE/NAME/online_summary.json -> D/runs/NAME/
#   epi_adaptive_runs PREV9 PREV10 the protocol's five epistemic-adaptive evaluations (docs/results/offline_labels'
#                                  three per-agent runs, docs/results/online_learning's two ensemble-learner runs)
#   sac_runs PREV9 EVAL            its four sac evaluations (session 9's two, and sac_s2_retry, sac_s3_retry in EVAL)
#   repeat_runs R0_PREFIX SUFFIX R1_PREFIX SEED...
#                                  per seed its repeat-0 and repeat-1 evaluations (R0_PREFIX<SEED>SUFFIX,
#                                  R1_PREFIX<SEED>SUFFIX, those found) "+"-joined, the seeds comma-joined: a --methods
#                                  spec of sensor_repeats/repeats_table.py
#   flat SPEC                      a repeat_runs spec as one comma list of evaluations (paired.py's input)
#   found NAME...                  for each NAME, the first BASE/NAME with a metrics.json over the folders in $BASES
#                                  (set by the collect.sh), comma-separated
#   pool OUT LIST                  the comma list's evaluations pooled into $P/OUT by online96/pool.py (none: nothing)
#   seeds LIST                     "1 seed" / "K seeds" for a comma list
#   opt LABEL FOLDER               LABEL=FOLDER for make_report.py when FOLDER has a metrics.json
#   seeds_table LABEL=FOLDER...   a pooled evaluation per method (online96/pool.py's, with per_run): its runs, pooled
#                                  success and clearing, success per run and a t interval over the runs
#   strategy_pairs                 the pairs of the 14k protocol: each strategy ($EPI $SAC $FIX $ALE $TOT, comma lists)
#                                  against the start ($START), and epistemic adaptive against each of the others
# A NAME without the file is skipped, and both always succeed, so a collect.sh under `set -e` goes on past a run
# that is not there yet.
have() {
  local base=$1 name; shift
  for name in "$@"; do [ -f "$base/$name/metrics.json" ] && echo "$base/$name"; done
  true
}
pair() {
  local folder
  [ -n "$2" ] && [ -n "$3" ] || return 0
  for folder in ${2//,/ } ${3//,/ }; do [ -f "$folder/metrics.json" ] || return 0; done
  echo "- $1: $(.venv/bin/python docs/results/online96/paired.py "$2" "$3" | tr '\n' ' ')"
}
keep_metrics() {
  local d=$1 base=$2; shift 2
  [ $# -gt 0 ] || set -- $(cd "$base" && ls -d */ */*/ 2>/dev/null | sed 's#/$##')
  _keep "$d/metrics" metrics.json "$base" "$@"
}
epi_adaptive_runs() {
  echo $1/epi_frames_s0_retry $1/epi_frames_s1_retry $1/epi_frames_s2_retry $2/epi_ens_s0 $2/epi_ens_s1
}
sac_runs() {
  echo $1/sac_frames_s0_retry $1/sac_frames_s1_retry $(have $2 sac_s2_retry sac_s3_retry)
}
found() {
  local name base out=()
  for name in "$@"; do
    for base in $BASES; do
      [ -f "$base/$name/metrics.json" ] && { out+=("$base/$name"); break; }
    done
  done
  (IFS=,; echo "${out[*]}")
}
flat() { echo "${1//+/,}"; }
repeat_runs() {
  local p0=$1 suffix=$2 p1=$3 s r out=(); shift 3
  for s in "$@"; do r=$(found $p0$s$suffix $p1$s$suffix); [ -n "$r" ] && out+=("${r//,/+}"); done
  (IFS=,; echo "${out[*]}")
}
pool() { [ -n "$2" ] && .venv/bin/python docs/results/online96/pool.py $P/$1 ${2//,/ } > /dev/null; true; }
seeds() { local commas=${1//[^,]/} k=0; [ -n "$1" ] && k=$(( ${#commas} + 1 )); [ $k = 1 ] && echo "1 seed" || echo "$k seeds"; }
opt() { [ -f "$2/metrics.json" ] && echo "$1=$2"; true; }
strategy_pairs() {
  pair "epistemic adaptive ($(seeds $EPI)) - the start (14k)" "$EPI" "$START"
  pair "sac ($(seeds $SAC)) - the start" "$SAC" "$START"
  pair "epistemic fixed ($(seeds $FIX)) - the start" "$FIX" "$START"
  pair "aleatoric adaptive ($(seeds $ALE)) - the start" "$ALE" "$START"
  pair "total adaptive ($(seeds $TOT)) - the start" "$TOT" "$START"
  pair "epistemic adaptive - sac" "$EPI" "$SAC"
  pair "epistemic adaptive - epistemic fixed" "$EPI" "$FIX"
  pair "epistemic adaptive - aleatoric adaptive" "$EPI" "$ALE"
  pair "epistemic adaptive - total adaptive" "$EPI" "$TOT"
}
keep_runs() { _keep "$1/runs" online_summary.json "${@:2}"; }
_keep() {
  local dest=$1 file=$2 base=$3 name; shift 3
  for name in "$@"; do
    [ -f "$base/$name/$file" ] && mkdir -p "$dest/$name" && cp "$base/$name/$file" "$dest/$name/"
  done
  true
}
seeds_table() {
  .venv/bin/python - "$@" <<'PY'
import json, sys
from pathlib import Path
print("| method | runs | success [%] | clearing [%] | success per run [%] | over runs [%] |")
print("| --- | --- | --- | --- | --- | --- |")
for spec in sys.argv[1:]:
    name, folder = spec.split("=", 1)
    m = json.loads(Path(folder, "metrics.json").read_text())
    r = m["per_run"]
    ci = r["grasp_success_rate_ci95"]
    print(f"| {name} | {len(r['grasp_success_rate'])} | {100 * m['grasp_success_rate']:.1f} ± {100 * m['grasp_success_rate_ci95']:.1f} "
          f"| {100 * m['clearing_rate']:.1f} ± {100 * m['clearing_rate_ci95']:.1f} "
          f"| {' / '.join(f'{100 * v:.1f}' for v in r['grasp_success_rate'])} "
          f"| {100 * r['grasp_success_rate_mean']:.1f}" + ("" if ci != ci else f" ± {100 * ci:.1f}") + " |")
PY
}
