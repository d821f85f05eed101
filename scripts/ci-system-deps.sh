#!/usr/bin/env bash
# System packages that let CI run every test instead of skipping some: Java (COCO metrics),
# Chromium (the HTML report's browser test) and a small TeX (compiling the LaTeX tables).
# Best effort: a package that cannot be installed only makes its tests skip, with a reason.
set -uo pipefail
SUDO=""; [ "$(id -u)" -eq 0 ] || SUDO="sudo"
./scripts/ensure-java.sh || { echo "error: Java is required" >&2; exit 1; }
want=()
command -v chromium >/dev/null 2>&1 || want+=(chromium)
command -v pdflatex >/dev/null 2>&1 || want+=(texlive-latex-base texlive-latex-recommended texlive-latex-extra)
if [ ${#want[@]} -gt 0 ]; then
  echo "installing ${want[*]}" >&2
  $SUDO apt-get update -qq \
    && DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${want[@]}" >/dev/null \
    || echo "warning: could not install ${want[*]}; their tests will skip" >&2
fi
exit 0
