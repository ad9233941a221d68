#!/usr/bin/env bash
# Runs the whole test suite (engine tests, then Blender tests with the real bpy module) on every supported
# Blender line, each in its own virtualenv set up by bootstrap.sh: 4.5 LTS (Python 3.11), 5.2 LTS and 5.3
# (Python 3.13). LDRM_BLENDER=4.5|5.2|5.3 runs one line. A line whose Python is not on this machine is skipped
# with a message saying what to install (under CI=true it fails instead). Extra arguments go to pytest.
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
log="$(mktemp -d)"
trap 'rm -rf "$log"' EXIT
status=0
summary=()
total_passed=0
total_failed=0
engine_keys=()
for line in $lines; do
  pyver="$(ldrm_line_python "$line")"
  if ! ldrm_find_python "$pyver" >/dev/null; then
    msg="Blender $line: skipped, needs Python $pyver (install it, e.g. pyenv install $pyver)"
    if [ "${CI:-}" = "true" ]; then msg="${msg/skipped/FAILED}"; status=1; fi
    echo "test: $msg" >&2
    summary+=("$msg")
    continue
  fi
  t0=$SECONDS
  if ! py="$(LDRM_BLENDER="$line" bash "$here/scripts/bootstrap.sh" --print-python)"; then
    summary+=("Blender $line: FAILED to set up its virtualenv"); status=1; continue
  fi
  t1=$SECONDS
  echo "===== Blender $line ($("$py" -c 'import bpy, numpy, sys; print("bpy", bpy.app.version_string, "| Python", sys.version.split()[0], "| numpy", numpy.__version__)' 2>/dev/null)) =====" >&2
  # The engine tests (tests/engine) never import bpy: on a line whose Python, numpy and OpenImageIO are exactly
  # those of a line already tested in this run (5.3 and 5.2), they would repeat the same run, so only the Blender
  # tests run there (keeps the whole suite within CI's 10 minutes on 2 cores).
  key="$("$py" -c 'import sys, numpy, OpenImageIO as o; print(sys.version.split()[0], numpy.__version__, o.VERSION_STRING)' 2>/dev/null)"
  suites=(tests)
  for seen in "${engine_keys[@]}"; do
    if [ "${seen#* }" = "$key" ]; then
      suites=(tests/blender)
      echo "test: Blender $line: engine tests skipped, same Python/numpy/OpenImageIO ($key) as Blender ${seen%% *}, which ran them" >&2
      break
    fi
  done
  [ "${suites[0]}" = "tests" ] && engine_keys+=("$line $key")
  "$py" -m pytest "${suites[@]}" "$@" 2>&1 | tee "$log/$line.txt"
  rc=${PIPESTATUS[0]}
  [ "$rc" -ne 0 ] && status=1
  result="$(grep -E '^=* ?[0-9]+ (passed|failed|error)|^[0-9]+ (passed|failed)|no tests ran' "$log/$line.txt" | tail -1 | sed 's/=//g; s/^ *//; s/ *$//')"
  summary+=("Blender $line: ${result:-pytest exit $rc} (set-up $((t1 - t0)) s, tests $((SECONDS - t1)) s)")
  p="$(grep -oE '[0-9]+ passed' <<<"$result" | awk '{s += $1} END {print s + 0}')"
  f="$(grep -oE '[0-9]+ (failed|errors?)' <<<"$result" | awk '{s += $1} END {print s + 0}')"
  total_passed=$((total_passed + ${p:-0}))
  total_failed=$((total_failed + ${f:-0}))
  [ "$rc" -ne 0 ] && [ "${f:-0}" -eq 0 ] && total_failed=$((total_failed + 1))
done
echo "===== summary =====" >&2
for s in "${summary[@]}"; do echo "$s"; done
echo "total: $total_passed passed, $total_failed failed"
exit $status
