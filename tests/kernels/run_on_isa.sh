#!/usr/bin/env bash
# run_on_isa.sh ISA TEST [ARGS...]: runs a kernel test with dispatch capped to ISA (PBAC_ISA), or
# exits 77 (ctest: skipped) when this CPU lacks the ISA, so that every ISA the machine has is
# tested and none is silently replaced by a lower one.
set -euo pipefail
isa=$1; shift
flags=$(grep -m1 '^flags' /proc/cpuinfo)
has() { for f in "$@"; do [[ " $flags " == *" $f "* ]] || return 1; done; }
case "$isa" in
  scalar) ;;
  avx2) has avx2 fma || { echo "run_on_isa: this CPU has no AVX2+FMA: skipped"; exit 77; } ;;
  avx512) has avx2 fma avx512f avx512bw avx512dq avx512vl \
            || { echo "run_on_isa: this CPU has no AVX-512 F/BW/DQ/VL: skipped"; exit 77; } ;;
  *) echo "run_on_isa: unknown ISA '$isa' (expected scalar, avx2 or avx512)" >&2; exit 2 ;;
esac
PBAC_ISA=$isa exec "$@"
