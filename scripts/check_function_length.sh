#!/usr/bin/env bash
# Fails when a function is too long or too branchy to read at once: over 80 lines, or over a
# cyclomatic complexity of 25 (the rule is the engine's; the Python side keeps to it too).
# Lambdas count as functions.
#
# Needs lizard from the project's virtual environment (.venv/bin/lizard, pinned in run.sh's
# Python packages: ./run.sh install puts it there).
set -euo pipefail

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
lizard="$root/.venv/bin/lizard"
if [[ ! -x "$lizard" ]]; then
    echo "check_function_length.sh needs lizard in the project's virtual environment ($lizard);" >&2
    echo "run ./run.sh install first." >&2
    exit 2
fi

status=0
# -w prints warnings only; lizard exits non-zero when there is any.
run() {
    if ! "$lizard" "$@"; then status=1; fi
}

cd "$root"
for dir in engine python benchmarks; do
    [[ -d $dir ]] && run -L 80 -C 25 -w "$dir"
done
if [[ $status -ne 0 ]]; then
    echo "functions over the limits above: split them into named helpers" >&2
fi
exit $status
