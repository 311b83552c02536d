#!/usr/bin/env bash
# Write constraints.txt: the exact versions of every distribution the test suite passed with.
#
#   scripts/update_constraints.sh            # newest releases pyproject.toml allows, full suite, then freeze
#   scripts/update_constraints.sh --no-test  # freeze without running the suite (say so in the commit)
#
# A fresh virtual environment (Python: $PYTHON, default python3) gets `pip install '.[test]'` with no
# constraints; only if `pytest` passes there is its `pip freeze` (less lenticad itself) written. .ci/run
# installs with PIP_CONSTRAINT=constraints.txt for the main test run.
set -euo pipefail
cd "$(dirname "$0")/.."
run_tests=1
[[ "${1:-}" == "--no-test" ]] && run_tests=0
venv="$(mktemp -d)/venv"
"${PYTHON:-python3}" -m venv "$venv"
. "$venv/bin/activate"
python -m pip install --quiet --upgrade pip
env -u PIP_CONSTRAINT pip install --quiet '.[test]'
if (( run_tests )); then
  pytest -q
fi
{
  echo "# The exact versions the test suite passed with ($(python -V), $(uname -m), $(date -u +%Y-%m-%d)$( ((run_tests)) || echo ', suite not run')),"
  echo "# written by scripts/update_constraints.sh; .ci/run installs with PIP_CONSTRAINT=constraints.txt."
  pip freeze --exclude-editable --all | grep -v -i -E '^(lenticad|pip|setuptools|wheel)(==| @)' | LC_ALL=C sort -f
} > constraints.txt.tmp
mv constraints.txt.tmp constraints.txt
echo "wrote constraints.txt ($(grep -vc '^#' constraints.txt) distributions)"
