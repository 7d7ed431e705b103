#!/usr/bin/env bash
# Set-up for `make demo` / `make test` (or by hand): prerequisites checked, the LIGGGHTS engine found, a
# virtual environment with silowf and its native modules built in place (incremental on later calls).
# No root needed; apt-get is used only as root, and only when wanted (SILOWF_APT). See docs/install.md.
#
#   VENV                  the virtual environment (default .venv)
#   PYTHON                the Python that creates it (default python3; 3.10 or newer)
#   SILOWF_EXTRAS         extras of silowf to install: "" (the core: `make demo`), "test" (`make test`),
#                         "lammps", "dask", "scipy", comma-separated (default "test")
#   SILOWF_APT            as root with apt-get: "yes" (default) installs what is missing, "no" never runs apt
#   SILOWF_APT_RECOMMENDS "yes": apt installs recommended packages too (liggghts recommends ParaView,
#                         about 437 MB); default: --no-install-recommends
#   SILOWF_LIGGGHTS       the LIGGGHTS binary to use (else `liggghts` on PATH, else an environment module)
#   SILOWF_NO_LIGGGHTS=1  set up without LIGGGHTS (cg, LAMMPS and the reference engine work without it)
#
# --check: check the prerequisites and find the engines, say what would be installed; change nothing.
set -euo pipefail
CHECK=
case "${1:-}" in
  --check) CHECK=1 ;;
  "") ;;
  *) echo "setup: unknown option '$1' (only --check)" >&2; exit 2 ;;
esac
cd "$(dirname "$0")/.."
VENV=${VENV:-.venv}
PYTHON=${PYTHON:-python3}
EXTRAS=${SILOWF_EXTRAS-test}

say() { echo "setup: $*"; }
missing=()            # one line per missing prerequisite (printed together when nothing can install them)
apt_pkgs=()           # the Debian packages that would provide them

apt_ok() {  # root, apt-get present, and apt wanted
  [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1 && [ "${SILOWF_APT:-yes}" != no ]
}
apt_install() {
  local rec=--no-install-recommends
  [ "${SILOWF_APT_RECOMMENDS:-no}" = yes ] && rec=
  if [ -n "$CHECK" ]; then say "would run: apt-get install ${rec:+$rec }$*"; return 0; fi
  say "apt-get install ${rec:+$rec }$*"
  export DEBIAN_FRONTEND=noninteractive
  if [ -z "${_apt_updated:-}" ]; then apt-get update -qq; _apt_updated=1; fi
  apt-get install -y -qq $rec "$@" >/dev/null
}
need() {  # need MESSAGE DEBIAN_PACKAGE
  missing+=("$1")
  apt_pkgs+=("$2")
}

# --- prerequisites: each checked, each missing one named with how to get it ---------------------------
if ! command -v "$PYTHON" >/dev/null 2>&1; then
  need "$PYTHON not found (Python 3.10 or newer; set PYTHON=/path/to/python3)" python3
elif ! "$PYTHON" -c 'import sys; sys.exit(sys.version_info < (3, 10))'; then
  need "$PYTHON is $("$PYTHON" -V 2>&1); silowf needs Python 3.10 or newer (set PYTHON=...)" python3
elif ! "$PYTHON" -c 'import os, sys, sysconfig
sys.exit(not os.path.isfile(os.path.join(sysconfig.get_path("include"), "Python.h")))'; then
  need "Python.h of $PYTHON not found (headers for the C++ modules: Debian/Ubuntu package python3-dev)" python3-dev
fi
if ! command -v "${CXX:-c++}" >/dev/null 2>&1 && ! command -v g++ >/dev/null 2>&1; then
  need "no C++17 compiler (${CXX:-c++} / g++; Debian/Ubuntu package g++, a cluster: 'module load gcc', or set CXX)" g++
fi
if ! command -v make >/dev/null 2>&1 && ! command -v ninja >/dev/null 2>&1; then
  need "neither make nor ninja found (CMake's build tool; Debian/Ubuntu package make)" make
fi
cmake_ok() {
  local v
  v=$(cmake --version 2>/dev/null | head -1 | grep -oE '[0-9]+\.[0-9]+' | head -1) || return 1
  [ -n "$v" ] && [ "$(printf '%s\n3.18\n' "$v" | sort -V | head -1)" = 3.18 ]
}
cmake_from_pip=
if ! cmake_ok; then
  if apt_ok; then
    need "CMake 3.18 or newer not on PATH" cmake
  else
    say "CMake 3.18 or newer not on PATH: CMake from PyPI goes into $VENV (pip package cmake)"
    cmake_from_pip=1
  fi
fi
if [ ${#missing[@]} -gt 0 ]; then
  if apt_ok; then
    printf 'setup: %s\n' "${missing[@]}"
    apt_install "${apt_pkgs[@]}"
  else
    printf 'setup: %s\n' "${missing[@]}" >&2
    echo "setup: as root on Debian/Ubuntu: apt-get install --no-install-recommends ${apt_pkgs[*]}" >&2
    exit 1
  fi
fi

# --- LIGGGHTS: $SILOWF_LIGGGHTS, PATH, an environment module, Spack; apt as root; else a note -----------
liggghts_from_module() {  # loads the first module named liggghts* (Lmod / Environment Modules)
  type module >/dev/null 2>&1 || return 1
  local m
  m=$(module -t avail 2>&1 | grep -iE '^liggghts(/|$)' | head -1) || true
  [ -n "$m" ] || return 1
  module load "$m" >/dev/null 2>&1 && command -v liggghts >/dev/null 2>&1 || return 1
  say "LIGGGHTS from environment module $m: $(command -v liggghts); run 'module load $m' before silowf" \
      "(or export SILOWF_LIGGGHTS=$(command -v liggghts))"
}
liggghts_from_spack() {
  command -v spack >/dev/null 2>&1 || return 1
  local p
  p=$(spack location -i liggghts 2>/dev/null) && [ -x "$p/bin/liggghts" ] || return 1
  say "LIGGGHTS from Spack: $p/bin/liggghts; run 'spack load liggghts' before silowf" \
      "(or export SILOWF_LIGGGHTS=$p/bin/liggghts)"
}
if [ "${SILOWF_NO_LIGGGHTS:-}" = 1 ]; then
  say "SILOWF_NO_LIGGGHTS=1: no LIGGGHTS (cg, LAMMPS and the reference engine work without it)"
elif [ -n "${SILOWF_LIGGGHTS:-}" ]; then
  if [ ! -f "$SILOWF_LIGGGHTS" ] || [ ! -x "$SILOWF_LIGGGHTS" ]; then
    echo "setup: SILOWF_LIGGGHTS=$SILOWF_LIGGGHTS is not an executable file (give the LIGGGHTS binary, or unset it)" >&2
    exit 1
  fi
  say "LIGGGHTS: $SILOWF_LIGGGHTS (SILOWF_LIGGGHTS)"
elif command -v liggghts >/dev/null 2>&1; then
  :
elif liggghts_from_module || liggghts_from_spack; then
  :
elif apt_ok; then
  if [ "${SILOWF_APT_RECOMMENDS:-no}" = yes ]; then
    say "installing LIGGGHTS (apt package liggghts) with its recommends (ParaView, about 437 MB)"
  else
    say "installing LIGGGHTS (apt package liggghts) without its recommends (ParaView, about 437 MB;" \
        "SILOWF_APT_RECOMMENDS=yes to include them)"
  fi
  apt_install liggghts openmpi-bin
else
  say "note: LIGGGHTS not found (SILOWF_LIGGGHTS unset, no 'liggghts' on PATH, no environment module or Spack" \
      "package); setting up without it: cg, LAMMPS (extra 'lammps') and the reference engine work, and" \
      "'make demo' runs with the reference engine. To add LIGGGHTS: docs/install.md (apt as root, Spack," \
      "a module, or 'silowf engines build-liggghts')"
fi

if [ -n "$CHECK" ]; then
  say "--check: prerequisites found; would install silowf${EXTRAS:+[$EXTRAS]} into $VENV (nothing changed)"
  exit 0
fi

# --- the virtual environment and silowf -----------------------------------------------------------------
pip_q() {  # pip, without the index-location warnings of some pip configurations
  "$VENV/bin/python" -m pip install -q "$@" 2> >(grep -v "^WARNING: Location" >&2)
}
if [ ! -x "$VENV/bin/python" ]; then
  say "creating $VENV ..."
  created=
  [ -e "$VENV" ] || created=1
  if ! "$PYTHON" -m venv "$VENV"; then
    [ -n "$created" ] && rm -rf "$VENV"  # the partial folder this call made
    if apt_ok; then
      apt_install python3-venv
      "$PYTHON" -m venv "$VENV"
    else
      echo "setup: '$PYTHON -m venv' failed (Debian/Ubuntu: package python3-venv; or PYTHON=another python3)" >&2
      exit 1
    fi
  fi
fi
stamp="$VENV/.build-deps"
if [ ! -f "$stamp" ]; then
  pip_q --upgrade pip
  pip_q "scikit-build-core>=1.0" "nanobind>=2.4"
  touch "$stamp"
fi
if [ -n "$cmake_from_pip" ] && [ ! -x "$VENV/bin/cmake" ]; then
  pip_q "cmake>=3.18"
fi
PATH="$(cd "$VENV" && pwd)/bin:$PATH"  # a CMake from PyPI, if any, comes first
export PATH
# Editable install without build isolation: CMake's build directory (build/) is reused, so a rebuild after
# a change to the C++ sources is incremental. A lock in that directory keeps two concurrent set-ups of this
# checkout (parallel sessions, make -j) from sharing one CMake build at once; other checkouts build apart.
mkdir -p build
exec 9>"build/.setup.lock"
flock 9
target="."
[ -n "$EXTRAS" ] && target=".[$EXTRAS]"
say "pip install -e '$target' into $VENV"
pip_q --no-build-isolation -e "$target"
