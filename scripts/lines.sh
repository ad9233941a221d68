# The supported Blender lines and the Python each needs (sourced by bootstrap.sh and test.sh).
# Keep in step with compat.SUPPORTED_LINES, blender_manifest.toml and requirements/blender-*.txt.
LDRM_LINES="4.5 5.2 5.3"

ldrm_line_python() {  # LINE -> the Python version its bpy wheel needs
  case "$1" in
    4.5) echo 3.11 ;;
    5.2|5.3) echo 3.13 ;;
    *) return 1 ;;
  esac
}

ldrm_find_python() {  # X.Y -> path of a working pythonX.Y (PYTHON, PATH, pyenv, /usr), or status 1
  local want="$1" cand root
  local -a cands=()
  [ -n "${PYTHON:-}" ] && cands+=("$PYTHON")
  cands+=("python$want")
  root="$( (pyenv root) 2>/dev/null || echo "$HOME/.pyenv")"
  for cand in "$root"/versions/"$want"*/bin/python"$want" /usr/local/bin/python"$want" /usr/bin/python"$want"; do
    [ -x "$cand" ] && cands+=("$cand")
  done
  for cand in "${cands[@]}"; do
    # a pyenv shim exists on PATH even when that version is not active: run it to be sure
    if "$cand" -c "import sys; sys.exit(0 if '%d.%d' % sys.version_info[:2] == '$want' else 1)" 2>/dev/null; then
      command -v "$cand"
      return 0
    fi
  done
  return 1
}

ldrm_pick_line() {  # the line to use: LDRM_BLENDER, else 5.2 with Python 3.13, else 4.5 with Python 3.11
  if [ -n "${LDRM_BLENDER:-}" ]; then
    if ! ldrm_line_python "$LDRM_BLENDER" >/dev/null; then
      echo "LDRM_BLENDER=$LDRM_BLENDER is not a supported Blender line; use one of: $LDRM_LINES" >&2
      return 1
    fi
    echo "$LDRM_BLENDER"
  elif ldrm_find_python 3.13 >/dev/null; then
    echo 5.2
  elif ldrm_find_python 3.11 >/dev/null; then
    echo 4.5
  else
    echo "no Python 3.13 (for Blender 5.2 LTS / 5.3) or 3.11 (for Blender 4.5 LTS) found: install Python 3.13 (e.g. pyenv install 3.13), or set PYTHON=/path/to/python3.13" >&2
    return 1
  fi
}
