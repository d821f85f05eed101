#!/usr/bin/env bash
# Java runs pycocoevalcap's tokenizer, METEOR and SPICE. Install a headless JRE when absent.
set -euo pipefail
if command -v java >/dev/null 2>&1; then exit 0; fi
echo "java not found: installing default-jre-headless" >&2
SUDO=""; [ "$(id -u)" -eq 0 ] || SUDO="sudo"
$SUDO apt-get update -qq
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq default-jre-headless >/dev/null
java -version
