#!/usr/bin/env bash
# Install everything the tests need, then run the whole suite: lint, format, types, pytest.
# This is the README's test command; .ci/run calls this same script.
#
# Python packages go into a virtual environment, .venv in the checkout (or $FDMS_VENV),
# created on first use: a stock Debian/Ubuntu Python refuses `pip install` outside one
# (PEP 668, "externally-managed-environment"), and a venv leaves the system alone.
set -euo pipefail
cd "$(dirname "$0")/.."

can_apt() { [ "$(id -u)" = "0" ] && command -v apt-get >/dev/null 2>&1; }
apt_updated=""
apt_install() {
  if [ -z "$apt_updated" ]; then apt-get update -qq; apt_updated=1; fi
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "$@" >/dev/null
}

# The browser tests drive Debian's Chromium (never a downloaded browser build).
if ! command -v chromium >/dev/null 2>&1; then
  if can_apt; then
    echo "== installing chromium (apt-get)"
    apt_install chromium
  else
    echo "error: chromium is not installed and cannot be installed here (needs root and apt-get);" >&2
    echo "       install Debian's 'chromium' package, then run this again." >&2
    exit 1
  fi
fi

PYTHON="${PYTHON:-python3}"
VENV="${FDMS_VENV:-.venv}"
venv_works() { [ -x "$VENV/bin/python" ] && "$VENV/bin/python" -m pip --version >/dev/null 2>&1; }
if ! venv_works; then
  echo "== creating the virtual environment $VENV"
  rm -rf "$VENV"  # a half-made one (Debian without python3-venv leaves one without pip)
  if ! "$PYTHON" -m venv "$VENV" 2>/dev/null; then
    rm -rf "$VENV"
    if can_apt; then
      # Debian/Ubuntu ship venv's pip bootstrap separately.
      echo "== installing python3-venv (apt-get)"
      apt_install python3-venv
      "$PYTHON" -m venv "$VENV"
    else
      echo "error: '$PYTHON -m venv' failed; on Debian/Ubuntu install the python3-venv package," >&2
      echo "       then run this again." >&2
      exit 1
    fi
  fi
fi
PY="$VENV/bin/python"

echo "== installing fdms-teleop with the test, ray and camera extras into $VENV"
# The ray extra is for tests/test_evaluation_ray.py (a sweep on a local Ray instance),
# the camera extra (MediaPipe, ~1 GB with jax and OpenCV) for tests/test_camera_mediapipe.py
# (the camera source end to end on rendered clips); a user's install needs neither
# (README: pip install -e .).
"$PY" -m pip install --quiet --disable-pip-version-check -e '.[test,ray,camera]'

echo "== ruff check";  "$PY" -m ruff check .
echo "== ruff format"; "$PY" -m ruff format --check .
echo "== mypy (synergies/)"; "$PY" -m mypy
echo "== pytest"
# One worker per core, at most 4 (pytest-xdist). A file's tests stay in one worker (its
# module fixtures, a served dashboard or a simulation, are built once), and the files
# that drive Chromium all in one (tests/conftest.py says why). Many tests wait on real
# time, a browser or a child process, so two workers on two cores finish sooner than
# one. `bash scripts/test.sh -n 0` runs the suite in one process.
"$PY" -m pytest -q -n auto --maxprocesses 4 --dist loadgroup "$@"
