#!/usr/bin/env bash
# Mutation testing of the scheduler, consistency, sensing and the planner's
# pruning and cost code (docs/testing.md). Needs the `mutation` extra:
#   .venv/bin/pip install -e '.[mutation]'
#   bash tests/mutation.sh            # or: bash tests/mutation.sh --max-children 1
# Mutants and results live in mutants/ (git-ignored); `.venv/bin/mutmut results`
# lists the survivors, `.venv/bin/mutmut show NAME` shows one.
set -euo pipefail
cd "$(dirname "$0")/.."
# A fresh Numba cache for this run (docs/testing.md): the on-disk cache checks only a
# kernel's own source file, so kernels compiled from an earlier state of src/ must not
# be reused. Exported: mutmut's forked test runs and their subprocesses inherit it.
NUMBA_CACHE_DIR="$(mktemp -d -t pacs-numba-cache-XXXXXX)"
export NUMBA_CACHE_DIR
trap 'rm -rf "$NUMBA_CACHE_DIR"' EXIT
# mutmut runs pytest in its own process and forks it per mutant: no xdist workers
# (pyproject's addopts asks for `-n auto`; a later `-n 0` wins).
export PYTEST_ADDOPTS="${PYTEST_ADDOPTS:-} -n 0"
planner=()
for f in prune costs new_costs min_new_cost _rest improvements _gains best_index best_cost _changed; do
    planner+=("pacs.gate.planner.x?Planner?${f}__mutmut_*")
done
planner+=("pacs.gate.search.x?SearchSpace?tentative__mutmut_*")
.venv/bin/mutmut run --max-children 2 "$@" \
    "pacs.core.scheduler.*" "pacs.core.consistency.*" "pacs.sensing.*" "${planner[@]}"
