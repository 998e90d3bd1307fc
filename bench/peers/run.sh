#!/usr/bin/env bash
# omnipbc side by side with its Python peers (bench/peers/README.md).
#   bench/peers/run.sh [--quick] [--repeat N] [--sweep-runs N] [--process-runs N] [--json FILE]
# Creates the peers' virtual environment if needed (setup.sh), builds the release binary
# (`cargo build --release -p omnipbc-cli`) unless OMNIPBC_BIN names one, and runs compare.py.
# Exit status: 0 the metrics agree, 1 they do not, 2 bad input.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/../.." && pwd)"

"$here/setup.sh"

if [ -z "${OMNIPBC_BIN:-}" ]; then
  (cd "$root" && cargo build --release -p omnipbc-cli)
  case "${CARGO_TARGET_DIR:-}" in
    "") target_dir="$root/target" ;;
    /*) target_dir="$CARGO_TARGET_DIR" ;;
    *) target_dir="$root/$CARGO_TARGET_DIR" ;;
  esac
  OMNIPBC_BIN="$target_dir/release/omnipbc"
fi

exec "$here/.venv/bin/python" "$here/compare.py" --omnipbc "$OMNIPBC_BIN" "$@"
