#!/bin/sh
# Install headless Chromium (Debian packages chromium + chromium-driver) for
# the browser tests (pytest -m browser) and for viewing animation.html.
#
# Idempotent: does nothing when the browser is already there. Uses sudo only
# when not run as root. Usage: sh viz/install_browser.sh
# CHROMIUM_BIN overrides the path checked (default /usr/bin/chromium).
set -eu

CHROMIUM_BIN="${CHROMIUM_BIN:-/usr/bin/chromium}"

if [ -x "$CHROMIUM_BIN" ]; then
    echo "install_browser: $CHROMIUM_BIN present ($("$CHROMIUM_BIN" --version 2>/dev/null || echo 'version unknown')); nothing to do"
    exit 0
fi

if [ "$(id -u)" -eq 0 ]; then
    SUDO=""
elif command -v sudo >/dev/null 2>&1; then
    SUDO="sudo"
else
    echo "install_browser: not root and sudo is not available; as root run: apt-get update && apt-get install -y chromium chromium-driver" >&2
    exit 1
fi

export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update
$SUDO apt-get install -y chromium chromium-driver

if [ ! -x "$CHROMIUM_BIN" ]; then
    echo "install_browser: apt-get finished but $CHROMIUM_BIN is missing" >&2
    exit 1
fi
echo "install_browser: installed $("$CHROMIUM_BIN" --version 2>/dev/null || echo chromium)"
