#!/usr/bin/env bash
# Run every command example of README.md (each line of its ```sh blocks), in a scratch directory,
# and report each one's exit code; exits 1 if any ended otherwise than expected.
#
#   scripts/readme_examples.sh [--with-suite] [--with-benchmarks]
#
# - The main job (the first set-up command) runs its `hybrid-tunnel run ...` part twice in a row
#   (the README says it can be repeated); the install before it is the venv this script uses.
# - The whole test suite (the second set-up command) runs only with --with-suite.
# - Benchmark lines (`benchmarks/...`) and mutation runs of kernels run only with
#   --with-benchmarks: the realtime ones want a quiet machine, a mutation run takes minutes.
# - `.venv/bin/...` lines run in the clone (their paths are relative to it); `ss ...` runs during a
#   lockstep run (it lists the run's sockets); the `nft` lines run as root in a scratch network
#   namespace (the host's firewall is left alone); the block for a full ROS 2 install runs only
#   where /opt/ros/jazzy exists. What cannot run here is listed as not run, with the reason.
# - The script never changes the clone's venv: an install line of the Development section
#   (`.venv/bin/pip install ...`) runs only with --with-benchmarks (the mutation runs that need it
#   run only then too), in a scratch copy of the clone with its own new venv, where the mutation
#   lines then run; without --with-benchmarks it is listed as not run.
# - A realtime run (`run` without `--clock lockstep`) passes only if it ended `done` (exit 0 and
#   the summary's "ended done"); on a machine without real-time scheduling one may end in fault,
#   and is then reported as failed, not accepted.
# - A command continued over lines (a trailing backslash) is run as one; a distributed run naming
#   an interface this machine does not have must be refused (exit 2, a config error); a run with
#   the console waits for the operator at the page: it must still be serving after 30 s, and the
#   operator's Ctrl-C then (SIGINT from `timeout --preserve-status -s INT`, which passes on the
#   run's own exit code instead of its 124) must end it as an interrupted run: the launcher's 130.
# - The files the examples name as the user's own (my_run.yaml, my_wing.yaml) are written first:
#   the embedded default run config and the thesis wing. out/freeflight/latest/profile.csv (played
#   by a feedforward example) comes from the `simulate freeflight --out out/freeflight` example, which
#   runs first.
set -u
REPO="$(cd "$(dirname "$0")/.." && pwd)"
VENV="${VENV:-$REPO/.venv}"
WITH_SUITE=0
WITH_BENCHMARKS=0
for arg in "$@"; do
  case "$arg" in
    --with-suite) WITH_SUITE=1 ;;
    --with-benchmarks) WITH_BENCHMARKS=1 ;;
    -h|--help) sed -n '2,/^set -u/p' "$0" | sed '$d'; exit 0 ;;
    *) echo "readme_examples.sh: unknown option $arg; expected --with-suite or --with-benchmarks" >&2; exit 2 ;;
  esac
done
WORK="$(mktemp -d /tmp/readme_examples.XXXXXX)"
export PATH="$VENV/bin:$PATH" ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
cd "$WORK" || exit 2
hybrid-tunnel config --show > my_run.yaml
cp "$REPO/sim_core/data/thesis_wing.yaml" my_wing.yaml

# the example lines, one per line: comments stripped, set-up chains reduced to their last command
mapfile -t EXAMPLES < <("$VENV/bin/python" - "$REPO/README.md" <<'PY'
import re, sys
text = open(sys.argv[1], encoding="utf-8").read()
lines = []
for block in re.findall(r"```sh\n(.*?)```", text, flags=re.S):
    if block.startswith("source /opt/ros/"):  # a block for a full ROS 2 install: one unit
        unit = ""
        for l in (l.strip() for l in block.splitlines() if l.strip()):
            unit += l + (" " if re.search(r"\b(do|then)$", l) else " ; ")
        lines.append("@ros " + unit.rstrip(" ;"))
        continue
    pending = ""
    for line in block.splitlines():
        line = re.sub(r"\s+#.*$", "", line).strip()
        if line.endswith("\\"):  # a continued command: joined with its next line
            pending += line[:-1].strip() + " "
            continue
        line = (pending + line).strip()
        pending = ""
        if line:
            lines.append(line)
simulate_ff = [l for l in lines if l.startswith("hybrid-tunnel simulate freeflight --out")]
print("\n".join(simulate_ff + [l for l in lines if l not in simulate_ff]))
PY
)

failed=0
ran=0
run_one() {  # run_one ACCEPTED_CODES COMMAND [NEEDLE]: passes on an accepted exit code (and,
  # given NEEDLE, an output line containing it)
  local accepted="$1" command="$2" needle="${3:-}" code
  echo "\$ $command"
  (cd "$WORK" && bash -c "$command") > "$WORK/last.log" 2>&1
  code=$?
  tail -n 4 "$WORK/last.log" | sed 's/^/    /'
  ran=$((ran + 1))
  if [[ " $accepted " != *" $code "* ]]; then
    echo "    -> exit $code, expected $accepted: FAILED"
    failed=$((failed + 1))
  elif [[ -n "$needle" ]] && ! grep -qF -- "$needle" "$WORK/last.log"; then
    echo "    -> exit $code, but no line with '$needle' in its output: FAILED"
    failed=$((failed + 1))
  else
    echo "    -> exit $code (expected: $accepted${needle:+, with '$needle'})"
  fi
}

DEV=""  # a scratch copy of the clone with its own venv, for the Development install lines
dev_clone() {  # dev_clone: make $DEV (once): the clone's files without its venv and outputs
  [[ -n "$DEV" ]] && return
  DEV="$WORK/dev_clone"
  mkdir -p "$DEV"
  tar -C "$REPO" --exclude=./.venv --exclude=./runs --exclude=./out -cf - . | tar -C "$DEV" -xf -
  python3 -m venv "$DEV/.venv"
}

skipped=0
skip() {  # skip REASON COMMAND: not runnable on this machine, said so, not counted as run
  echo "\$ $2"
  echo "    -> not run: $1"
  skipped=$((skipped + 1))
}

during_a_run() {  # during_a_run COMMAND: COMMAND while a lockstep run is on (its sockets exist)
  local out="$WORK/during_run" pid waited=0
  (cd "$WORK" && hybrid-tunnel run feedback --clock lockstep --duration 30 --out "$out") \
    > "$WORK/during_run.log" 2>&1 &
  pid=$!
  until ss -uanp 2>/dev/null | grep -q python || (( waited >= 120 )); do
    sleep 1; waited=$((waited + 1))
  done
  run_one "0" "$1"
  kill -INT "$pid" 2>/dev/null; wait "$pid" 2>/dev/null
}

in_netns() {  # in_netns COMMAND...: the nft lines in a scratch network namespace, as root
  local ns="readme_examples_$$" line
  if [[ $(id -u) != 0 ]] && ! command -v sudo >/dev/null; then
    for line in "$@"; do skip "needs root (sudo) for nft" "$line"; done
    return
  fi
  local as_root=""; [[ $(id -u) != 0 ]] && as_root="sudo"
  $as_root ip netns add "$ns" || { for line in "$@"; do skip "no network namespace" "$line"; done; return; }
  for line in "$@"; do  # sudo inside the namespace: root already, so dropped
    run_one "0" "${line//sudo nft/$as_root ip netns exec $ns nft}"
  done
  $as_root ip netns delete "$ns"
}

NFT_LINES=()
for line in "${EXAMPLES[@]}"; do
  [[ "$line" == *"nft "* ]] && NFT_LINES+=("$line")
done

for line in "${EXAMPLES[@]}"; do
  if [[ "$line" == "@ros "* ]]; then
    if [[ -f /opt/ros/jazzy/setup.bash ]]; then
      run_one "0" "${line#@ros }"
    else
      skip "needs a full ROS 2 Jazzy install (/opt/ros/jazzy; the README says so)" "${line#@ros }"
    fi
    continue
  fi
  if [[ "$line" == *"nft "* ]]; then
    if [[ "$line" == "${NFT_LINES[0]}" ]]; then in_netns "${NFT_LINES[@]}"; fi
    continue
  fi
  if [[ "$line" == "ss "* ]]; then
    during_a_run "$line"
    continue
  fi
  if [[ "$line" == .venv/bin/pip\ * ]]; then  # an install: never into the clone's venv
    if [[ $WITH_BENCHMARKS == 1 ]]; then
      dev_clone
      run_one "0" "cd '$DEV' && $line"
    else
      skip "installs into the clone's venv, which this script leaves alone; --with-benchmarks runs it in a scratch copy with its own venv" "$line"
    fi
    continue
  fi
  if [[ "$line" == .venv/bin/python\ tools/mutation_test.py\ [a-z]* && "$line" != *--list* ]]; then
    if [[ $WITH_BENCHMARKS == 1 ]]; then
      dev_clone
      run_one "0" "cd '$DEV' && $line"  # where the install line above put mutmut
    else
      echo "(skipped: $line; minutes per kernel, --with-benchmarks runs it)"
    fi
    continue
  fi
  if [[ "$line" == .venv/bin/* && "$line" != .venv/bin/python\ benchmarks/* ]]; then
    run_one "0" "cd '$REPO' && $line"  # paths relative to the clone, as the README runs them
    continue
  fi
  if [[ "$line" == python3\ -m\ venv* ]]; then
    last="${line##*&& }"
    if [[ "$last" == *pytest* ]]; then
      if [[ $WITH_SUITE == 1 ]]; then
        run_one "0" "cd '$REPO' && ruff check . && mypy && python -m pytest"
      else
        echo "(skipped: the whole test suite; --with-suite runs it)"
      fi
      continue
    fi
    last="${last#.venv/bin/}"
    run_one "0" "$last"
    run_one "0" "$last"  # the README's main job again: a new run beside the first
    continue
  fi
  if [[ "$line" == .venv/bin/python\ benchmarks/* ]]; then
    if [[ $WITH_BENCHMARKS == 1 ]]; then
      run_one "0" "cd '$REPO' && ${line#.venv/bin/}"
    else
      echo "(skipped: $line; --with-benchmarks runs it)"
    fi
    continue
  fi
  if [[ "$line" == *"--console"* ]]; then  # serves the page until the operator's Ctrl-C
    run_one "130" "timeout --preserve-status -k 30 -s INT 30 $line"
    continue
  fi
  if [[ "$line" == *"--interface "* ]] && ! ip link show "$(sed 's/.*--interface \([^ ]*\).*/\1/' <<<"$line")" >/dev/null 2>&1; then
    run_one "2" "$line"  # a distributed run naming an interface this machine lacks: refused
    continue
  fi
  if [[ "$line" == "hybrid-tunnel run "* && "$line" != *"--clock lockstep"* ]]; then
    run_one "0" "$line" "ended done"
    continue
  fi
  run_one "0" "$line"
done
echo "readme_examples: $ran commands run in $WORK, $failed failed, $skipped not runnable here"
[[ $failed == 0 ]]
