#!/usr/bin/env bash
# Reproduce the paper's study (Meradi et al. 2022, Section 3) in the ROS 2 graph and write a report.
# Usage: scripts/reproduce_paper.sh --help (modes and gain sets listed from the registries).
set -eo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# shellcheck source=scripts/lib_usage.sh
source "$ROOT/scripts/lib_usage.sh"
usage() {
  usage_lists
  cat <<EOF
Reproduce the paper's study (Meradi et al. 2022, Section 3) in the ROS 2 graph and write a report.

usage: scripts/reproduce_paper.sh [--out DIR] [--runs DIR] [--quick] [--modes LIST]
                                  [--gain-sets LIST] [--report-only]

Runs the study's scenarios
$(usage_wrap "$USAGE_STUDY_SCENARIOS" '  ')
with every available controller (case 2 also with DSMC with saturation; smc and ibc on the
Table 3 lines only; a mode this build cannot load is skipped with a note) for each gain set, one
run_scenario.sh run each, then analyses the bags: DIR/REPORT.md (Table 3 beside the paper's,
every claim checked: holds / does not hold) and DIR/figures/*.png.

  --modes LIST      comma separated, of: $USAGE_MODES (default: all of them)
  --gain-sets LIST  comma separated, of: $USAGE_GAIN_SETS (default: tuned,paper)
  --out DIR         the report (default: docs/report)
  --runs DIR        the runs: bags, logs (default: bags/reproduce)
  --quick           durations and disturbance windows x0.3: a smoke run
                    (DIR = bags/reproduce-quick/report, runs in bags/reproduce-quick)
  --report-only     rebuild the report from the runs already in the runs folder
  -h, --help        this text
EOF
}

OUT="" RUNS="" QUICK="" MODES="" GAINSETS="tuned,paper" REPORT_ONLY=""
while [ $# -gt 0 ]; do
  case "$1" in
    --out) OUT="${2:?--out needs a value}"; shift 2;;
    --runs) RUNS="${2:?--runs needs a value}"; shift 2;;
    --quick) QUICK=1; shift;;
    --modes) MODES="${2:?--modes needs a value}"; shift 2;;
    --gain-sets) GAINSETS="${2:?--gain-sets needs a value}"; shift 2;;
    --report-only) REPORT_ONLY=1; shift;;
    -h|--help) usage; exit 0;;
    *) echo "reproduce_paper: unknown argument '$1'" >&2; usage >&2; exit 2;;
  esac
done
if [ -n "$QUICK" ]; then
  RUNS="${RUNS:-$ROOT/bags/reproduce-quick}"; OUT="${OUT:-$RUNS/report}"
else
  RUNS="${RUNS:-$ROOT/bags/reproduce}"; OUT="${OUT:-$ROOT/docs/report}"
fi
source "$ROOT/scripts/lib_common.sh"; qp_ensure_setup "$ROOT"
# shellcheck disable=SC1091
source "$ROOT/scripts/env.sh"
read -r -a SCENARIOS <<< "$(python -m quad_psmc.cli.registry study-scenarios)"   # the claims' scenarios
mkdir -p "$RUNS" "$OUT"
RUNS="$(cd "$RUNS" && pwd)"; OUT="$(cd "$OUT" && pwd)"
quickflag=(); [ -n "$QUICK" ] && quickflag=(--quick)

build_report() {
  echo "analysing the runs and writing the report ..."
  python -m quad_psmc.cli.report build "$RUNS" --out "$OUT" "${quickflag[@]}"
}
if [ -n "$REPORT_ONLY" ]; then build_report; exit $?; fi

[ -n "$MODES" ] || MODES="$(python -m quad_psmc.cli.registry modes --sep ,)"   # every registered mode
IFS=',' read -r -a want_modes <<< "$MODES"
IFS=',' read -r -a gain_sets <<< "$GAINSETS"
known_gains="$(python -m quad_psmc.cli.registry gain-sets --sep ,)"
for g in "${gain_sets[@]}"; do
  case ",$known_gains," in *",$g,"*) ;; *) echo "reproduce_paper: unknown gain set '$g' ($known_gains)" >&2; exit 2;; esac
done

notes="$RUNS/notes.txt" index="$RUNS/index.tsv"
: > "$notes"
printf 'scenario\tcontroller\tmode\tgain_set\tstatus\texit_status\twall_s\trun_dir\tmessage\n' > "$index"

# Which of the wanted controllers this build can load.
mapfile -t modes < <(python -m quad_psmc.cli.registry loadable-modes --sep $'\n' 2> >(tee -a "$notes") \
                     | grep -Fx -f <(printf '%s\n' "${want_modes[@]}"))
[ ${#modes[@]} -gt 0 ] || { echo "reproduce_paper: no controller available" >&2; exit 1; }
has_mode() { local x; for x in "${modes[@]}"; do [ "$x" = "$1" ] && return 0; done; return 1; }

# Scenario copies: --quick shortens them; case 2 also gets DSMC with saturation (controller: {dsmc: {saturate: true}}).
declare -A SCEN_FILE DURATION
for s in "${SCENARIOS[@]}"; do
  for variant in base sat; do
    [ "$variant" = sat ] && { [ "$s" = case2_square_wind ] && has_mode dsmc || continue; }
    extra=(); [ "$variant" = sat ] && extra=(--saturate)
    line="$(python -m quad_psmc.cli.report derive-scenario "$s" --out "$RUNS/scenarios/$variant/$s.yaml" \
            "${quickflag[@]}" "${extra[@]}")"
    SCEN_FILE[$s/$variant]="${line%%$'\t'*}"; DURATION[$s/$variant]="${line##*$'\t'}"
  done
done

# The run list: scenario, controller label, mode, variant, gain set.
runs=()
for g in "${gain_sets[@]}"; do
  for s in "${SCENARIOS[@]}"; do
    for m in "${modes[@]}"; do
      # SMC and IBC are Table 3's comparison (straight line); the paper gives no gains for them,
      # so their paper set is a copy of the tuned one: run them once
      if [ "$m" = smc ] || [ "$m" = ibc ]; then
        case "$s" in table3_*) ;; *) continue;; esac
        [ "$g" = "${gain_sets[0]}" ] || continue
      fi
      runs+=("$s $m $m base $g")
      if [ "$m" = dsmc ] && [ "$s" = case2_square_wind ]; then runs+=("$s dsmc-sat dsmc sat $g"); fi
    done
  done
done
n=${#runs[@]}
echo "reproduce_paper: $n runs (modes: ${modes[*]}; gain sets: ${gain_sets[*]}${QUICK:+; quick}) -> $RUNS"

cur_pid="" watch_pid=""
on_signal() {
  echo; echo "reproduce_paper: interrupted; stopping the current run" >&2
  [ -n "$cur_pid" ] && kill -INT "$cur_pid" 2>/dev/null && wait "$cur_pid" 2>/dev/null
  [ -n "$watch_pid" ] && kill "$watch_pid" 2>/dev/null
  exit 130
}
trap on_signal INT TERM

t_all=$(date +%s.%N)
i=0; failed=0
for r in "${runs[@]}"; do
  read -r s label m variant g <<< "$r"
  i=$((i + 1))
  name="$s-$label-$g"; dir="$RUNS/$name"
  rm -rf "$dir"; mkdir -p "$RUNS/logs"
  t0=$(date +%s.%N)
  QUAD_PSMC_PROGRESS=0 "$ROOT/scripts/run_scenario.sh" "${SCEN_FILE[$s/$variant]}" "$m" --out "$dir" \
    --gain-set "$g" > "$RUNS/logs/$name.log" 2>&1 < /dev/null &
  cur_pid=$!
  python -m quad_psmc.cli.progress watch "$dir/logs/plant.heartbeat" --pid "$cur_pid" --label "[$i/$n] $name" &
  watch_pid=$!
  rc=0; wait "$cur_pid" || rc=$?
  cur_pid=""
  wait "$watch_pid" 2>/dev/null || true
  watch_pid=""
  wall=$(python -c "print(f'{$(date +%s.%N) - $t0:.1f}')")
  # the plant's last word, e.g. "finished: 2000 steps, 20.00 s simulated in 4.10 s"
  fin="$(grep -h -E 'steps, [0-9.]+ s simulated' "$dir/logs/plant.log" 2>/dev/null | tail -n 1 \
         | sed -e 's/.*\[plant\]: //' -e 's/ (.*//' || true)"
  if [ "$rc" -eq 0 ]; then
    status=ok msg=""
    echo "[$i/$n] $name: ok (${fin:-done}); $wall s wall"
  else
    status=failed failed=$((failed + 1))
    # the first complaint names the cause (later lines are the clean-up)
    msg="$(grep -m1 -E '^(run_scenario|error|[a-z_]+: error)' "$RUNS/logs/$name.log" \
           || grep -v '^\s*$' "$RUNS/logs/$name.log" | tail -n 1 || true)"; msg="${msg//$'\t'/ }"
    echo "[$i/$n] $name: FAILED (exit $rc) after $wall s wall: $msg"
  fi
  printf '%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\n' "$s" "$label" "$m" "$g" "$status" "$rc" "$wall" "$name" "$msg" >> "$index"
done
wall_all=$(python -c "print(f'{$(date +%s.%N) - $t_all:.0f}')")
echo "reproduce_paper: $n runs in $wall_all s ($failed failed; a failed run's bag is still analysed when it exists)"
build_report
