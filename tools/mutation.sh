#!/usr/bin/env bash
# Mutation testing of the planner, the trajectory profiles and the Agile Eye (not run in CI).
#
# Run it from a virtual environment that has spmkit's dependencies and mutmut but NOT spmkit
# itself (an installed or editable spmkit would be imported instead of the mutants, and every
# mutant would "survive"):
#   python3 -m venv /tmp/mut && /tmp/mut/bin/pip install numpy scipy pyyaml matplotlib tqdm \
#       joblib pytest hypothesis jax mutmut && PATH=/tmp/mut/bin:$PATH bash tools/mutation.sh
#
#   bash tools/mutation.sh            every mutant (about 4 700; hours on 2 cores)
#   bash tools/mutation.sh 600 0      a uniform random sample of 600 mutants, seed 0
#
# Configuration: [tool.mutmut] in pyproject.toml. Prints the counts and the mutation score
# (killed + timeout) / (checked), with a 95 % interval for a sample.
set -euo pipefail
cd "$(dirname "$0")/.."
python -c "import spmkit" 2>/dev/null && { echo "spmkit is installed in this environment: see the header" >&2; exit 2; }
sample=${1:-0}
seed=${2:-0}
rm -rf mutants
names=()
if [ "$sample" -gt 0 ]; then
  # generate the mutants (no test run), then draw the sample from their names
  python -m mutmut run --max-children "${MUTMUT_CHILDREN:-2}" "no-such-mutant" >/dev/null 2>&1 || true
  mapfile -t names < <(python - "$sample" "$seed" <<'PY'
import json, pathlib, random, sys
keys = sorted(k for meta in pathlib.Path("mutants").rglob("*.meta")
              for k in json.loads(meta.read_text())["exit_code_by_key"])
random.Random(int(sys.argv[2])).shuffle(keys)
print("\n".join(keys[: int(sys.argv[1])]))
PY
)
fi
python -m mutmut run --max-children "${MUTMUT_CHILDREN:-2}" "${names[@]}" || true
python - "${#names[@]}" <<'PY'
import json, math, pathlib, sys
from mutmut.stats import status_by_exit_code  # mutmut's own reading of the exit codes

counts, survivors = {}, []
for meta in pathlib.Path("mutants").rglob("*.meta"):
    for name, code in json.loads(meta.read_text())["exit_code_by_key"].items():
        s = status_by_exit_code[code]
        counts[s] = counts.get(s, 0) + 1
        if s in ("survived", "no tests"):
            survivors.append(f"{name}: {s}")
checked = sum(v for k, v in counts.items() if k not in ("not checked", "skipped"))
killed = sum(counts.get(k, 0) for k in ("killed", "timeout", "segfault"))
p = killed / max(checked, 1)
half = 1.96 * math.sqrt(p * (1 - p) / max(checked, 1))
print(counts)
print(f"mutation score: {killed}/{checked} = {100 * p:.1f} %"
      + (f" (95 % interval +-{100 * half:.1f})" if int(sys.argv[1]) else ""))
pathlib.Path("mutants/survivors.txt").write_text("\n".join(sorted(survivors)) + "\n")
print("survivors: mutants/survivors.txt (python -m mutmut show NAME)")
PY
