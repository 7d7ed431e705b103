#!/usr/bin/env bash
# One-shot set-up for a fresh machine: LIGGGHTS from apt, a virtual environment, silowf and its native
# modules built in place (incremental on later calls). Used by `make demo` and `make test`.
set -euo pipefail
cd "$(dirname "$0")/.."
VENV=${VENV:-.venv}
PYTHON=${PYTHON:-python3}

if ! command -v liggghts >/dev/null 2>&1; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    echo "setup: installing LIGGGHTS (apt package liggghts) ..."
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq
    apt-get install -y -qq liggghts openmpi-bin >/dev/null
  else
    echo "setup: LIGGGHTS is missing; install it with 'sudo apt-get install liggghts'" >&2
    exit 1
  fi
fi

if [ ! -x "$VENV/bin/python" ]; then
  echo "setup: creating $VENV ..."
  "$PYTHON" -m venv "$VENV"
fi
stamp="$VENV/.build-deps"
if [ ! -f "$stamp" ]; then
  "$VENV/bin/python" -m pip install -q --upgrade pip 2> >(grep -v "^WARNING: Location" >&2)
  "$VENV/bin/python" -m pip install -q "scikit-build-core>=1.0" "nanobind>=2.4" 2> >(grep -v "^WARNING: Location" >&2)
  touch "$stamp"
fi
# Editable install without build isolation: CMake's build directory (build/) is reused, so a rebuild
# after a change to the C++ sources is incremental.
# A lock keeps two concurrent set-ups (parallel sessions, make -j) from sharing one CMake build at once.
exec 9>"${TMPDIR:-/tmp}/silowf-build.lock"
flock 9
pip_install() {  # pip, without the index-location warnings of this machine's pip configuration
  "$VENV/bin/python" -m pip install -q "$@" 2> >(grep -v "^WARNING: Location" >&2)
}
pip_install --no-build-isolation -e ".[test]"
