# shellcheck shell=bash
# Start, watch and stop a quad_psmc node graph from the shell (sourced by run_scenario.sh).
# Every process started here is stopped on exit, Ctrl-C (exit 130) or a failing node.

GRAPH_PIDS=()
GRAPH_NAMES=()
GRAPH_PARAMS=("${GRAPH_PARAMS[@]}")  # NODE:NAME:=VALUE overrides, set by the caller
GRAPH_DOMAIN_LOCK=""
GRAPH_KILLED=0
GRAPH_FAULT_DIR=""   # each node's last word (QUAD_PSMC_FAULT_FILE), kept off the run folder's disk
GRAPH_WATCHDOG_S=${GRAPH_WATCHDOG_S:-2}    # a SIGSTOPped node is detected within this (+0.1 s)
GRAPH_HEARTBEAT_S=${GRAPH_HEARTBEAT_S:-5}  # a hung plant is detected within this (+1 s)
GRAPH_PROGRESS_PID=""
GRAPH_EXIT_S=${GRAPH_EXIT_S:-20}           # a plant whose run has ended gets this long to exit

# Pick a free ROS_DOMAIN_ID (1..100) unless one is set, so parallel runs never cross-talk.
graph_claim_domain() {
  if [ -n "${ROS_DOMAIN_ID:-}" ]; then return 0; fi
  local dir=/tmp/quad_psmc-domains id i start
  mkdir -p "$dir"
  start=$(( ($$ % 100) ))
  for i in $(seq 0 99); do
    id=$(( (start + i) % 100 + 1 ))
    if mkdir "$dir/$id" 2>/dev/null; then
      echo $$ > "$dir/$id/pid"; GRAPH_DOMAIN_LOCK="$dir/$id"; export ROS_DOMAIN_ID=$id; return 0
    fi
    # a lock whose owner is gone is stale
    if ! kill -0 "$(cat "$dir/$id/pid" 2>/dev/null || echo 0)" 2>/dev/null; then
      rm -rf "$dir/$id"
      if mkdir "$dir/$id" 2>/dev/null; then
        echo $$ > "$dir/$id/pid"; GRAPH_DOMAIN_LOCK="$dir/$id"; export ROS_DOMAIN_ID=$id; return 0
      fi
    fi
  done
  echo "run_scenario: no free ROS_DOMAIN_ID in 1..100 (see $dir)" >&2; return 1
}

_graph_index_of() {
  local i
  for i in "${!GRAPH_NAMES[@]}"; do if [ "${GRAPH_NAMES[$i]}" = "$1" ]; then echo "$i"; fi; done
  return 0
}

# _graph_wait_exit PID SECONDS: true once PID is gone
_graph_wait_exit() {
  local deadline=$((SECONDS + $2))
  while kill -0 "$1" 2>/dev/null && [ $SECONDS -lt "$deadline" ]; do sleep 0.05; done
  ! kill -0 "$1" 2>/dev/null
}

# graph_progress OUT LABEL: the progress line of the run (QUAD_PSMC_PROGRESS=0: none), on stderr:
# live on a terminal, a line every 10 s otherwise. It follows the plant's heartbeat file.
graph_progress() {
  [ "${QUAD_PSMC_PROGRESS:-1}" = 0 ] && return 0
  python -m quad_psmc.cli.progress watch "$1/logs/plant.heartbeat" --pid $$ --label "$2" < /dev/null &
  GRAPH_PROGRESS_PID=$!
}

# graph_progress_stop: end the progress line (before a message, or at the end of the run)
graph_progress_stop() {
  [ -n "$GRAPH_PROGRESS_PID" ] || return 0
  kill -TERM "$GRAPH_PROGRESS_PID" 2>/dev/null || true
  wait "$GRAPH_PROGRESS_PID" 2>/dev/null || true
  GRAPH_PROGRESS_PID=""
}

# _graph_say MESSAGE: one line on stderr, below the progress line
_graph_say() {
  graph_progress_stop
  echo "$*" >&2
}

graph_stop() {
  local i pid p r
  graph_progress_stop
  [ ${#GRAPH_PIDS[@]} -eq 0 ] && { _graph_release_domain; return 0; }
  for pid in "${GRAPH_PIDS[@]}"; do kill -CONT "$pid" 2>/dev/null || true; done  # a SIGSTOPped node
  # The plant first: it publishes the run's end (with the reason) and the recorder, which
  # waits for that, then closes the bag by itself.
  p=$(_graph_index_of plant); r=$(_graph_index_of recorder)
  if [ -n "$p" ] && kill -0 "${GRAPH_PIDS[$p]}" 2>/dev/null; then
    kill -INT "${GRAPH_PIDS[$p]}" 2>/dev/null || true
    _graph_wait_exit "${GRAPH_PIDS[$p]}" 5 || true
  fi
  [ -n "$r" ] && { _graph_wait_exit "${GRAPH_PIDS[$r]}" 3 || true; }
  for pid in "${GRAPH_PIDS[@]}"; do kill -INT "$pid" 2>/dev/null || true; done
  for i in "${!GRAPH_PIDS[@]}"; do
    pid=${GRAPH_PIDS[$i]}
    if ! _graph_wait_exit "$pid" 5; then
      kill -TERM "$pid" 2>/dev/null || true
      if ! _graph_wait_exit "$pid" 2; then
        kill -KILL "$pid" 2>/dev/null || true; GRAPH_KILLED=1
        _graph_say "run_scenario: ${GRAPH_NAMES[$i]} did not stop; killed"
      fi
    fi
    wait "$pid" 2>/dev/null || true
  done
  GRAPH_PIDS=()
  # A SIGKILLed FastDDS participant leaves shared-memory segments behind.
  if [ "$GRAPH_KILLED" = 1 ] && command -v fastdds >/dev/null 2>&1; then fastdds shm clean >/dev/null 2>&1 || true; fi
  _graph_release_domain
}

_graph_release_domain() {
  if [ -n "$GRAPH_DOMAIN_LOCK" ]; then rm -rf "$GRAPH_DOMAIN_LOCK"; GRAPH_DOMAIN_LOCK=""; fi
  if [ -n "$GRAPH_FAULT_DIR" ]; then rm -rf "$GRAPH_FAULT_DIR"; GRAPH_FAULT_DIR=""; fi
}

# _graph_reason OUT NAME [PATTERN]: why a node stopped: its fault file (written even when the run
# folder's disk is full), else the first log line matching PATTERN, else the log's last line.
_graph_reason() {
  local f="${GRAPH_FAULT_DIR:+$GRAPH_FAULT_DIR/$2.fault}" line=""
  [ -n "$f" ] && [ -s "$f" ] && line=$(head -n 1 "$f" 2>/dev/null)
  [ -z "$line" ] && [ -n "${3:-}" ] && line=$(grep -m1 -E "$3" "$1/logs/$2.log" 2>/dev/null)
  [ -z "$line" ] && line=$(tail -n 1 "$1/logs/$2.log" 2>/dev/null)
  echo "${line:-(no log: is the disk of the run folder full?)}"
}

graph_on_signal() {
  set +e   # the clean-up must run to its end whatever a killed helper command returns
  _graph_say "run_scenario: interrupted; stopping the graph"
  graph_stop
  exit 130
}

# graph_start OUT NODE... : start each node with its parameter file, logs in OUT/logs/.
graph_start() {
  local out=$1 node; shift
  trap 'set +e; graph_stop' EXIT
  trap graph_on_signal INT TERM
  local p; local -a extra
  # nodes stop by themselves if this script dies without cleaning up (SIGKILL)
  export QUAD_PSMC_EXIT_WITH_PARENT=1
  # in memory (/dev/shm) if possible: a full disk under the run folder must not hide why it failed
  GRAPH_FAULT_DIR=$(mktemp -d /dev/shm/quad_psmc-run.XXXXXX 2>/dev/null || mktemp -d 2>/dev/null || true)
  for node in "$@"; do
    extra=()
    for p in "${GRAPH_PARAMS[@]}"; do [ "${p%%:*}" = "$node" ] && extra+=(-p "${p#*:}"); done
    # `python -m` rather than `ros2 run`: the same node main without two extra interpreter starts
    # (ros2's and the entry-point script's package-metadata scan), about 0.2 s of CPU per node
    QUAD_PSMC_FAULT_FILE="${GRAPH_FAULT_DIR:+$GRAPH_FAULT_DIR/$node.fault}" \
      python -m "quad_psmc.nodes.${node}_node" --ros-args --params-file "$out/params/$node.yaml" -r __node:="$node" \
      "${extra[@]}" > "$out/logs/$node.log" 2>&1 < /dev/null &
    GRAPH_PIDS+=($!)
    GRAPH_NAMES+=("$node")
  done
}

# graph_wait OUT : until the plant and the recorder have finished; a node failing first stops the run.
graph_wait() {
  local out=$1 i pid name rc plant_rc="" rec_rc="" plant_i rec_i
  local -a exited=()
  for i in "${!GRAPH_NAMES[@]}"; do
    [ "${GRAPH_NAMES[$i]}" = plant ] && plant_i=$i
    [ "${GRAPH_NAMES[$i]}" = recorder ] && rec_i=$i
  done
  local -a stopped_since=()
  local hb="$out/logs/plant.heartbeat" age state limit
  while :; do
    for i in "${!GRAPH_PIDS[@]}"; do
      pid=${GRAPH_PIDS[$i]}; name=${GRAPH_NAMES[$i]}
      [ -n "${exited[$i]:-}" ] && continue
      if kill -0 "$pid" 2>/dev/null; then
        # watchdog: a node stopped (SIGSTOP, state T) for more than GRAPH_WATCHDOG_S seconds
        state=$(awk '{print $3}' "/proc/$pid/stat" 2>/dev/null || true)
        if [ "$state" = T ]; then
          [ -z "${stopped_since[$i]:-}" ] && stopped_since[$i]=$SECONDS
          if [ $((SECONDS - stopped_since[i])) -ge "$GRAPH_WATCHDOG_S" ]; then
            _graph_say "run_scenario: node '$name' is stopped (SIGSTOP?) for ${GRAPH_WATCHDOG_S} s; stopping the run"
            graph_stop; return 1
          fi
        else
          stopped_since[$i]=""
        fi
        continue
      fi
      rc=0; wait "$pid" 2>/dev/null || rc=$?
      exited[$i]=$rc
      [ "$rc" -ge 128 ] && GRAPH_KILLED=1   # died by a signal: its DDS shared memory is left behind
      if [ "$i" = "$plant_i" ]; then plant_rc=$rc
      elif [ "$i" = "$rec_i" ]; then rec_rc=$rc
      elif [ "$rc" != 0 ] && [ -z "$plant_rc" ]; then
        # a helper node exits 0 only once the plant has announced the end of the run
        _graph_say "run_scenario: node '$name' exited with status $rc during the run: $(_graph_reason "$out" "$name")"
        graph_stop; return 1
      fi
    done
    if [ -n "$plant_rc" ] && [ "$plant_rc" != 0 ]; then
      _graph_say "run_scenario: plant failed (status $plant_rc): $(_graph_reason "$out" plant error)"
      # give the recorder a moment to close the bag with the fault in it
      local t=$((SECONDS + 5)); while [ -z "$rec_rc" ] && kill -0 "${GRAPH_PIDS[$rec_i]}" 2>/dev/null && [ $SECONDS -lt $t ]; do sleep 0.1; done
      graph_stop; return 1
    fi
    if [ -n "$rec_rc" ] && [ "$rec_rc" != 0 ]; then
      local why; why=$(_graph_reason "$out" recorder 'error')
      [ "$rec_rc" -ge 128 ] && why="killed by signal $((rec_rc - 128)); the bag is unclosed: its intact chunks are readable, \`ros2 run quad_psmc bag-recover $out/bag\` closes it"
      _graph_say "run_scenario: recorder failed (status $rec_rc): $why"
      graph_stop; return 1
    fi
    if [ -n "$plant_rc" ] && [ -n "$rec_rc" ]; then graph_stop; return 0; fi
    # watchdog: a plant that is alive but no longer beats (hung)
    if [ -z "$plant_rc" ] && [ -f "$hb" ]; then
      # (commands here may be hit by the Ctrl-C meant for the graph: never let that end the script)
      age=$(stat -c %Y "$hb" 2>/dev/null || true)
      [ -n "$age" ] && age=$(( $(date +%s) - age )) || age=0
      # once the run has ended (its status published) the plant only lingers and exits: a slow
      # exit on a loaded machine is not a hung step
      limit=$GRAPH_HEARTBEAT_S
      case "$(cat "$hb" 2>/dev/null || true)" in *ended*) limit=$GRAPH_EXIT_S;; esac
      if [ "$age" -ge "$limit" ]; then
        _graph_say "run_scenario: plant unresponsive (no heartbeat for ${age} s); stopping the run"
        # its Python stacks into its log (faulthandler, see ros/node_main.py), then stop
        kill -USR1 "${GRAPH_PIDS[$plant_i]}" 2>/dev/null || true; sleep 0.3 || true
        graph_stop; return 1
      fi
    fi
    sleep 0.1 || true
  done
}
