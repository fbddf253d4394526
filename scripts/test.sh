#!/usr/bin/env bash
# Install everything the tests need, then run the whole suite: lint, format, types, pytest.
# This is the README's test command; .ci/run calls this same script.
set -euo pipefail
cd "$(dirname "$0")/.."

# The browser tests drive Debian's Chromium (never a downloaded browser build).
if ! command -v chromium >/dev/null 2>&1; then
  if [ "$(id -u)" = "0" ] && command -v apt-get >/dev/null 2>&1; then
    echo "== installing chromium (apt-get)"
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null
  else
    echo "error: chromium is not installed and cannot be installed here (needs root and apt-get);" >&2
    echo "       install Debian's 'chromium' package, then run this again." >&2
    exit 1
  fi
fi

echo "== installing fdms-teleop with the test extra"
python -m pip install --quiet --disable-pip-version-check -e '.[test]'

echo "== ruff check";  python -m ruff check .
echo "== ruff format"; python -m ruff format --check .
echo "== mypy (synergies/)"; python -m mypy
echo "== pytest"
python -m pytest -q "$@"
