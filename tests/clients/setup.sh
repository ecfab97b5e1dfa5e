#!/usr/bin/env bash
# Installs the client libraries the test suite reads outputs with, on first use:
# Python packages into .venv-tests/ (pinned in requirements.txt) and Node packages into
# tests/clients/node_modules (pinned in package.json / package-lock.json).
# Idempotent and safe to call from parallel tests (a lock serialises the install).
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(cd "$here/../.." && pwd)"
venv="$root/.venv-tests"
stamp="$venv/.installed-$(sha256sum "$here/requirements.txt" | cut -c1-16)"
nstamp="$here/node_modules/.installed-$(cat "$here/package.json" "$here/package-lock.json" | sha256sum | cut -c1-16)"
exec 9>"$root/.clients-setup.lock"
flock 9
if [ ! -f "$stamp" ]; then
  python3 -m venv "$venv"
  "$venv/bin/python" -m pip install --quiet --disable-pip-version-check -r "$here/requirements.txt"
  touch "$stamp"
fi
if [ ! -f "$nstamp" ]; then
  (cd "$here" && npm ci --silent --no-audit --no-fund)
  touch "$nstamp"
fi
echo "$venv/bin/python"
