#!/usr/bin/env bash
# Creates bench/peers/.venv with the pinned numpy and scipy of requirements.txt.
# Idempotent: an existing environment that already has exactly these versions is kept;
# otherwise it is (re)created. Needs python3 >= 3.11 (tomllib) with the venv module.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
venv="$here/.venv"
req="$here/requirements.txt"
stamp="$venv/.requirements.txt"

if ! python3 -c 'import sys; sys.exit(0 if sys.version_info >= (3, 11) else 1)'; then
  echo "bench/peers/setup.sh: python3 >= 3.11 is needed (tomllib); found $(python3 --version 2>&1)" >&2
  exit 1
fi

if [ -x "$venv/bin/python" ] && [ -f "$stamp" ] && cmp -s "$req" "$stamp" \
  && "$venv/bin/python" -c 'import numpy, scipy' 2>/dev/null; then
  exit 0
fi

echo "bench/peers/setup.sh: creating $venv" >&2
python3 -m venv --clear "$venv"
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check -r "$req"
cp "$req" "$stamp"
