#!/usr/bin/env bash
# Creates (or updates) the Python environment the tests use as an independent reference,
# outside the clone: ${COTNAV_VENV:-$HOME/.cache/cotnav-venv}. Tests find it there, or through
# COTNAV_PYTHON.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
venv="${COTNAV_VENV:-$HOME/.cache/cotnav-venv}"
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv"
fi
stamp="$venv/.cotnav-requirements"
if ! cmp -s "$here/requirements-test.txt" "$stamp" 2>/dev/null; then
  "$venv/bin/pip" install --quiet --disable-pip-version-check -r "$here/requirements-test.txt"
  cp "$here/requirements-test.txt" "$stamp"
fi
echo "python test environment: $venv"
