#!/usr/bin/env bash
# Mutation testing of the planner, the trajectory profiles and the Agile Eye (not run in CI:
# it takes hours on 2 cores). Run it from a virtual environment that has spmkit's
# dependencies and mutmut but NOT spmkit itself (an installed or editable spmkit would be
# imported instead of the mutants, and every mutant would "survive"):
#   python3 -m venv /tmp/mut && /tmp/mut/bin/pip install numpy scipy pyyaml matplotlib tqdm \
#       joblib pytest hypothesis jax mutmut && PATH=/tmp/mut/bin:$PATH bash tools/mutation.sh
# Configuration: [tool.mutmut] in pyproject.toml. Extra arguments go to `mutmut run` (e.g.
# a mutant name pattern). Prints the counts and the mutation score (killed + timeout) /
# (all - skipped).
set -euo pipefail
cd "$(dirname "$0")/.."
python -c "import spmkit" 2>/dev/null && { echo "spmkit is installed in this environment: see the header" >&2; exit 2; }
rm -rf mutants
python -m mutmut run --max-children "${MUTMUT_CHILDREN:-2}" "$@" || true
python -m mutmut export-cicd-stats >/dev/null
python - <<'PY'
import json
s = json.load(open("mutants/mutmut-cicd-stats.json"))
tested = s["total"] - s.get("skipped", 0)
killed = s["killed"] + s.get("timeout", 0)
print({k: v for k, v in s.items() if isinstance(v, int)})
print(f"mutation score: {killed}/{tested} = {100 * killed / max(tested, 1):.1f} %")
PY
