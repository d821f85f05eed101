#!/usr/bin/env bash
# A C compiler and the Python headers let `pip install` compile the interpreter core with mypyc
# (vheval/_core.py). Best effort: without them the pure-Python core installs (same results,
# slower) and `vheval doctor` says so.
set -uo pipefail
PY="${1:-python3}"
has_headers() { "$PY" -c 'import os, sysconfig; raise SystemExit(not os.path.isfile(os.path.join(sysconfig.get_paths()["include"], "Python.h")))'; }
if command -v cc >/dev/null 2>&1 && has_headers; then exit 0; fi
want=(gcc)
has_headers || want+=("$("$PY" -c 'import sys; print(f"python{sys.version_info[0]}.{sys.version_info[1]}-dev")')")
echo "installing ${want[*]} (to compile the interpreter core)" >&2
SUDO=""; [ "$(id -u)" -eq 0 ] || SUDO="sudo -n"  # best effort: never prompt for a password
$SUDO apt-get update -qq \
  && DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${want[@]}" >/dev/null \
  || echo "warning: could not install ${want[*]}: vheval installs its pure-Python core (slower)" >&2
exit 0
