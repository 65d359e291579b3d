#!/usr/bin/env bash
# Installs Debian's headless-capable Chromium for the browser test
# (tests/live_browser.rs) when it is missing. Idempotent: does nothing when
# `chromium` (or `chromium-browser`) is already on PATH. Runs as root, no sudo.
set -euo pipefail

if command -v chromium >/dev/null 2>&1 || command -v chromium-browser >/dev/null 2>&1; then
  exit 0
fi
if [ "$(id -u)" -ne 0 ]; then
  echo "error: Chromium is not installed, and installing it needs root (apt-get);" >&2
  echo "run this script as root, or install Debian's 'chromium' package yourself." >&2
  exit 1
fi
export DEBIAN_FRONTEND=noninteractive
apt-get update
apt-get install -y --no-install-recommends chromium
command -v chromium >/dev/null 2>&1
