#!/usr/bin/env bash
# Creates .venv (Python 3.12) and installs uncgrasp with its extras. Idempotent: a stamp file
# records the pyproject.toml it installed, so a second run with nothing changed costs nothing.
set -euo pipefail
cd "$(dirname "$0")/.."

find_python312() {
  local candidates=(python3.12)
  if command -v pyenv >/dev/null 2>&1; then
    candidates+=("$(pyenv root)"/versions/3.12*/bin/python3.12)
  fi
  candidates+=(/root/.pyenv/versions/3.12*/bin/python3.12 /usr/local/bin/python3.12 /usr/bin/python3.12)
  for c in "${candidates[@]}"; do
    # A pyenv shim may exist and still fail, so ask the interpreter itself.
    if "$c" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 12))' >/dev/null 2>&1; then
      echo "$c"; return 0
    fi
  done
  return 1
}

EXTRAS="${UNCGRASP_EXTRAS:-sim,online,test}"
STAMP=.venv/.uncgrasp-installed
WANT="$(sha256sum pyproject.toml | cut -d' ' -f1) $EXTRAS"

if [ -f "$STAMP" ] && [ "$(cat "$STAMP")" = "$WANT" ] && [ -x .venv/bin/python ]; then
  exit 0
fi

if [ ! -x .venv/bin/python ]; then
  PY=$(find_python312) || { echo "error: uncgrasp needs Python 3.12 (lerobot 0.7.x requires >= 3.12) and no python3.12 was found on PATH or under pyenv. Install Python 3.12 and rerun." >&2; exit 1; }
  echo "Creating .venv with $PY"
  "$PY" -m venv .venv
fi

.venv/bin/python -m pip install --quiet --upgrade pip
echo "Installing uncgrasp[$EXTRAS] into .venv (first time: a few minutes, ~2.5 GB)"
.venv/bin/python -m pip install --quiet -e ".[$EXTRAS]"

# robosuite depends on opencv-python (GUI build), lerobot on opencv-python-headless (< 4.15);
# both ship the same `cv2` package and the last one installed wins. We keep only the headless
# build, in lerobot's range: there is no screen here and nothing of ours opens a window.
if .venv/bin/python -m pip show opencv-python >/dev/null 2>&1; then
  .venv/bin/python -m pip uninstall --quiet -y opencv-python
fi
.venv/bin/python -m pip install --quiet --force-reinstall --no-deps "opencv-python-headless>=4.9,<4.15"

echo "$WANT" > "$STAMP"
echo "Setup done: .venv ready"
