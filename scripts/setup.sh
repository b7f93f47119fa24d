#!/usr/bin/env bash
# Set up sparedof from nothing: a virtual environment in .venv with the package
# and all its extras installed in editable mode.
#   bash scripts/setup.sh            # for running sparedof
#   bash scripts/setup.sh --browser  # also Debian's chromium, for the browser tests
set -euo pipefail
cd "$(dirname "$0")/.."
PYTHON=${PYTHON:-python3}

if [ "${1:-}" = "--browser" ]; then
  if ! command -v chromium >/dev/null 2>&1 && [ ! -x /usr/bin/chromium ]; then
    echo "setup: installing Debian's chromium (for the headless browser tests)"
    SUDO=""
    [ "$(id -u)" -ne 0 ] && SUDO="sudo"
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq chromium >/dev/null
  fi
fi

if [ ! -x .venv/bin/python ]; then
  echo "setup: creating .venv with $($PYTHON --version)"
  "$PYTHON" -m venv .venv
fi
.venv/bin/python -m pip install -q --upgrade pip
.venv/bin/python -m pip install -q -e ".[all]"
echo "setup: done ($(.venv/bin/python -c 'import sparedof; print("sparedof", sparedof.__version__)'))"
