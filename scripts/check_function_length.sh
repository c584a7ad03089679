#!/usr/bin/env bash
# Fails when a function is too long or too branchy to read at once: over 80 lines, or (in the
# C++ engine) over a cyclomatic complexity of 25. Lambdas count as functions.
#
# Needs lizard from the project's virtual environment (.venv/bin/lizard, installed with the
# project's dev dependencies).
set -euo pipefail

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
lizard="$root/.venv/bin/lizard"
if [[ ! -x "$lizard" ]]; then
    echo "check_function_length.sh needs lizard in the project's virtual environment ($lizard);" >&2
    echo "install the project's dev dependencies into .venv first." >&2
    exit 2
fi

status=0
# -w prints warnings only; lizard exits non-zero when there is any.
run() {
    if ! "$lizard" "$@"; then status=1; fi
}

cd "$root"
[[ -d engine ]] && run -L 80 -C 25 -w engine
[[ -d python ]] && run -L 80 -w python
[[ -d benchmarks ]] && run -L 80 -w benchmarks
if [[ $status -ne 0 ]]; then
    echo "functions over the limits above: split them into named helpers" >&2
fi
exit $status
