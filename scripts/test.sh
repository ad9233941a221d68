#!/usr/bin/env bash
# Runs the whole test suite (engine tests, then Blender tests with the real bpy module) on every supported
# Blender line, each in its own virtualenv set up by bootstrap.sh: 4.5 LTS (Python 3.11), 5.2 LTS and 5.3
# (Python 3.13). LDRM_BLENDER=4.5|5.2|5.3 runs one line. A line whose Python is not on this machine is skipped
# with a message saying what to install (under CI=true it fails instead). Extra arguments go to pytest.
#
# The lines are set up side by side, then tested side by side (LDRM_TEST_JOBS=1: one after the other): one
# line's tests keep about 1.4 of 2 cores busy (measured), so running them together fills the machine. Each
# line's output is printed whole when it finishes. Mesa's software-GL shader cache is shared by the lines and
# kept between runs in build/shader-cache (compiled shaders only; it changes no result: a cold cache cost
# 23 s more on the first EEVEE test, measured).
set -uo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
source "$here/scripts/lines.sh"
cd "$here"

if [ -n "${LDRM_BLENDER:-}" ]; then
  ldrm_line_python "$LDRM_BLENDER" >/dev/null || { echo "LDRM_BLENDER=$LDRM_BLENDER is not a supported Blender line; use one of: $LDRM_LINES" >&2; exit 2; }
  lines="$LDRM_BLENDER"
else
  lines="$LDRM_LINES"
fi
jobs="${LDRM_TEST_JOBS:-3}"
export MESA_SHADER_CACHE_DIR="${MESA_SHADER_CACHE_DIR:-$here/build/shader-cache}"
mkdir -p "$MESA_SHADER_CACHE_DIR"
log="$(mktemp -d)"
trap 'rm -rf "$log"' EXIT
status=0
declare -A summary=() py=() setup_s=()
start=$SECONDS

# ----- set up every line's virtualenv (side by side) --------------------------------------------------------
setup_line() {  # LINE: writes $log/LINE.py (the venv's python) or $log/LINE.failed
  local line="$1" t0=$SECONDS p
  if p="$(LDRM_BLENDER="$line" bash "$here/scripts/bootstrap.sh" --print-python 2>"$log/$line.setup")"; then
    echo "$p" >"$log/$line.py"
  else
    touch "$log/$line.failed"
  fi
  echo $((SECONDS - t0)) >"$log/$line.setup_s"
}
todo=()
for line in $lines; do
  pyver="$(ldrm_line_python "$line")"
  if ! ldrm_find_python "$pyver" >/dev/null; then
    msg="Blender $line: skipped, needs Python $pyver (install it, e.g. pyenv install $pyver)"
    if [ "${CI:-}" = "true" ]; then msg="${msg/skipped/FAILED}"; status=1; fi
    echo "test: $msg" >&2
    summary[$line]="$msg"
    continue
  fi
  todo+=("$line")
  if [ "$jobs" -gt 1 ]; then setup_line "$line" & else setup_line "$line"; fi
done
wait
ready=()
for line in "${todo[@]}"; do
  setup_s[$line]="$(cat "$log/$line.setup_s")"
  if [ -f "$log/$line.failed" ]; then
    cat "$log/$line.setup" >&2
    summary[$line]="Blender $line: FAILED to set up its virtualenv"; status=1
  else
    grep -v "^WARNING: Location" "$log/$line.setup" >&2
    py[$line]="$(cat "$log/$line.py")"
    ready+=("$line")
  fi
done

# ----- which suites each line runs --------------------------------------------------------------------------
# The engine tests (tests/engine) never import bpy: on a line whose Python, numpy and OpenImageIO are exactly
# those of another line in this run (5.3 and 5.2 today), they would repeat the same run, so only the Blender
# tests run there, less the few expensive render measurements that other line makes (LDRM_RENDERS_MEASURED_ON;
# the list and why each one's code path is still covered: tests/blender/conftest.py, MEASURED_ON_ONE_LINE).
declare -A suites=() header=() measured_on=()
engine_keys=()
for line in "${ready[@]}"; do
  p="${py[$line]}"
  header[$line]="===== Blender $line ($("$p" -c 'import bpy, numpy, sys; print("bpy", bpy.app.version_string, "| Python", sys.version.split()[0], "| numpy", numpy.__version__)' 2>/dev/null)) ====="
  key="$("$p" -c 'import sys, numpy, OpenImageIO as o; print(sys.version.split()[0], numpy.__version__, o.VERSION_STRING)' 2>/dev/null)"
  suites[$line]="tests"
  for seen in "${engine_keys[@]}"; do
    if [ "${seen#* }" = "$key" ]; then
      suites[$line]="tests/blender"
      measured_on[$line]="${seen%% *}"
      header[$line]+=$'\n'"test: Blender $line: engine tests skipped, same Python/numpy/OpenImageIO ($key) as Blender ${seen%% *}, which ran them"
      break
    fi
  done
  [ "${suites[$line]}" = "tests" ] && engine_keys+=("$line $key")
done

# ----- run the lines' tests (side by side), print each line's output when it ends ---------------------------
run_line() {  # LINE [pytest args]
  local line="$1" t0=$SECONDS
  shift
  LDRM_RENDERS_MEASURED_ON="${measured_on[$line]:-}" "${py[$line]}" -m pytest ${suites[$line]} "$@" >"$log/$line.txt" 2>&1
  echo $? >"$log/$line.rc"
  echo $((SECONDS - t0)) >"$log/$line.tests_s"
}
report_line() {
  local line="$1" rc result p f
  echo "${header[$line]}" >&2
  cat "$log/$line.txt"
  rc="$(cat "$log/$line.rc")"
  [ "$rc" -ne 0 ] && status=1
  result="$(grep -E '^=* ?[0-9]+ (passed|failed|error)|^[0-9]+ (passed|failed)|no tests ran' "$log/$line.txt" | tail -1 | sed 's/=//g; s/^ *//; s/ *$//')"
  summary[$line]="Blender $line: ${result:-pytest exit $rc} (set-up ${setup_s[$line]} s, tests $(cat "$log/$line.tests_s") s)"
  p="$(grep -oE '[0-9]+ passed' <<<"$result" | awk '{s += $1} END {print s + 0}')"
  f="$(grep -oE '[0-9]+ (failed|errors?)' <<<"$result" | awk '{s += $1} END {print s + 0}')"
  total_passed=$((total_passed + ${p:-0}))
  total_failed=$((total_failed + ${f:-0}))
  [ "$rc" -ne 0 ] && [ "${f:-0}" -eq 0 ] && total_failed=$((total_failed + 1))
}
total_passed=0
total_failed=0
declare -A pid_of=()
reported=()
for line in "${ready[@]}"; do
  if [ "$jobs" -gt 1 ]; then
    run_line "$line" "$@" &
    pid_of[$line]=$!
  else
    run_line "$line" "$@"
    report_line "$line"
  fi
done
if [ "$jobs" -gt 1 ]; then
  left=("${ready[@]}")
  while [ "${#left[@]}" -gt 0 ]; do
    wait -n 2>/dev/null || true
    still=()
    for line in "${left[@]}"; do
      if [ -f "$log/$line.tests_s" ]; then wait "${pid_of[$line]}" 2>/dev/null; report_line "$line"; else still+=("$line"); fi
    done
    left=("${still[@]}")
  done
fi

echo "===== summary =====" >&2
for line in $lines; do [ -n "${summary[$line]:-}" ] && echo "${summary[$line]}"; done
echo "total: $total_passed passed, $total_failed failed ($((SECONDS - start)) s wall, $jobs job(s))"
exit $status
