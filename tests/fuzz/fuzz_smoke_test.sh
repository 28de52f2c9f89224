#!/usr/bin/env bash
# Builds the libFuzzer targets with clang (ASan + UBSan + coverage on pbac::core) in their own
# folder and runs each for a few seconds from its seed corpus; any crash, leak, sanitizer report
# or unexpected error kind fails. Usage: fuzz_smoke_test.sh SOURCE_DIR BUILD_DIR [SECONDS]
set -eu
src="$1"; build="$2"; seconds="${3:-10}"
if ! command -v clang++ >/dev/null; then echo "clang++ not installed (scripts/install_deps.sh)"; exit 1; fi
cmake -S "$src" -B "$build" -DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++ \
  -DCMAKE_BUILD_TYPE=RelWithDebInfo -DPBAC_FUZZ=ON -DPBAC_BUILD_TESTS=OFF -DPBAC_BUILD_BENCH=OFF \
  >"$build.configure.log" 2>&1 || { cat "$build.configure.log"; exit 1; }
cmake --build "$build" -j 2 --target fuzz_checkpoint_reader fuzz_settings fuzz_safetensors_reader >"$build.build.log" 2>&1 \
  || { tail -30 "$build.build.log"; exit 1; }
for target in checkpoint_reader settings safetensors_reader; do
  corpus=$(mktemp -d)
  cp "$src/tests/fuzz/corpus/${target%%_*}"/* "$corpus"/
  "$build/tests/fuzz/fuzz_$target" -max_total_time="$seconds" -rss_limit_mb=2048 \
    -print_final_stats=1 "$corpus" >"$build.$target.log" 2>&1 \
    || { tail -40 "$build.$target.log"; rm -rf "$corpus"; exit 1; }
  grep -E "stat::number_of_executed_units" "$build.$target.log" | sed "s/^/fuzz_$target: /"
  rm -rf "$corpus"
done
echo "fuzz_smoke_test: no findings"
