#!/usr/bin/env bash
# An ensemble of paper-profile runs: for each CODE, MEMBERS runs of `lampreyib run CODE --profile paper`
# that differ only in numerics.perturb_seed (1..MEMBERS), every node displaced at t = 0 by a Gaussian of
# EPS grid spacings (numerics.perturb_nodes_h), two runs at a time. Run from the root of a clean clone
# (the package of that tree is used, and named in each run's provenance):
#   bash dev/swimming/ensemble.sh OUT MEMBERS EPS CODE [CODE ...]
# e.g. bash dev/swimming/ensemble.sh /work/runs/ensemble 8 1e-9 VLWs 000S
# SET="numerics.dt=5e-5 …" (optional) changes entries of the configuration too, the same for every member.
# Each run goes to OUT/CODE_pSEED (its configuration beside it as OUT/CODE_pSEED.json); a run already
# finished is skipped and an interrupted one resumed (--resume), so the script can be started again.
set -euo pipefail
out=$1; members=$2; eps=$3; shift 3
py=${PYTHON:-python}
export PYTHONPATH="$PWD${PYTHONPATH:+:$PYTHONPATH}"
mkdir -p "$out"
jobs=()
for code in "$@"; do
  for k in $(seq 1 "$members"); do
    cfg="$out/${code}_p$k.json"
    $py -m lampreyib config --profile paper --code "$code" | $py -c "
import json, sys
d = json.load(sys.stdin)
d['numerics']['perturb_nodes_h'] = float(sys.argv[1])
d['numerics']['perturb_seed'] = int(sys.argv[2])
for item in sys.argv[4].split():
    key, val = item.split('=', 1)
    sec, name = key.split('.')
    d[sec][name] = json.loads(val)
json.dump(d, open(sys.argv[3], 'w'), indent=1, ensure_ascii=False)" "$eps" "$k" "$cfg" "${SET:-}"
    jobs+=("$code $cfg $out/${code}_p$k")
  done
done
printf '%s\n' "${jobs[@]}" | xargs -P 2 -L 1 bash -c '
  code=$0 cfg=$1 dir=$2
  if [ -f "$dir/run.h5" ]; then echo "done already: $dir"; exit 0; fi
  extra=(); [ -d "$dir" ] && extra=(--resume)
  '"$py"' -m lampreyib run "$code" --profile paper --config "$cfg" --out "$dir" --no-progress "${extra[@]}" > "$dir.log" 2>&1 \
    && echo "finished: $dir" || echo "FAILED: $dir (see $dir.log)"'
