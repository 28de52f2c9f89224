#!/usr/bin/env bash
# Every experiment file (experiments/*.toml) expands: `pbac sweep FILE --dry-run` validates every
# run's configuration with pbac train's parser and lists as many runs as the file's grid holds
# (algorithms x tasks x seeds x crossed values x variants, counted here from the TOML by
# Python's tomllib). Nothing runs; the paper-scale files are checked this way only.
# Usage: experiments_test.sh SOURCE_DIR PATH_TO_PBAC PYTHON
set -u
src=$(readlink -f "$1")
pbac=$(readlink -f "$2")
python="$3"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
cd "$tmp" || exit 1
failures=0
checked=0
for file in "$src"/experiments/*.toml; do
  name=$(basename "$file")
  want=$("$python" - "$file" <<'PY'
import sys, tomllib
spec = tomllib.load(open(sys.argv[1], "rb"))
def seeds(s):
    if isinstance(s, list):
        return len(s)
    n = 0
    for part in s.split(","):
        a, _, b = part.partition("-")
        n += int(b or a) - int(a) + 1
    return n
def flat(table):
    for k, v in table.items():
        if isinstance(v, dict):
            yield from flat(v)
        else:
            yield v
crossed = 1
for v in flat(spec.get("set", {})):
    if isinstance(v, list):
        crossed *= len(v)
print(len(spec["algos"]) * len(spec["envs"]) * seeds(spec["seeds"]) * crossed * max(1, len(spec.get("variants", {}))))
PY
  ) || { echo "FAIL: $name: tomllib cannot read it"; failures=$((failures + 1)); continue; }
  if ! "$pbac" sweep "$file" --dry-run >"$tmp/out" 2>"$tmp/err"; then
    echo "FAIL: $name: pbac sweep --dry-run: $(tail -3 "$tmp/err")"; failures=$((failures + 1)); continue
  fi
  head -1 "$tmp/out" | grep -q ": $want runs (nothing is started or written)" \
    || { echo "FAIL: $name: expected $want runs: $(head -1 "$tmp/out")"; failures=$((failures + 1)); }
  rows=$(($(wc -l <"$tmp/out") - 2))  # below the summary line and the column header
  [ "$rows" = "$want" ] || { echo "FAIL: $name: $rows rows listed, expected $want"; failures=$((failures + 1)); }
  [ -e "$tmp/sweeps" ] || [ -e "$tmp/runs" ] && { echo "FAIL: $name: --dry-run wrote files"; failures=$((failures + 1)); }
  checked=$((checked + 1))
done
[ "$checked" -ge 3 ] || { echo "FAIL: only $checked experiment files found in $src/experiments"; exit 1; }
[ "$failures" -eq 0 ] || exit 1
echo "experiments_test: $checked experiment files expand"
