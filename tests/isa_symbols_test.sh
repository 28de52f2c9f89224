#!/usr/bin/env bash
# isa_symbols_test.sh OBJECT...: the ISA confinement rule, checked on the compiled objects.
# A translation unit compiled with an ISA's flags (*_avx2.cc, *_avx512.cc) must not define a weak
# symbol outside that ISA's own namespace: the linker keeps one copy of each weak symbol (inline
# functions, template instantiations), and if another translation unit compiled for a lower ISA
# defines the same one, that code could be picked for it and run on a CPU without the ISA.
# Objects of other translation units are ignored. An argument may be a ;-separated list (CMake's
# $<TARGET_OBJECTS:...>).
set -uo pipefail
status=0
checked=0
objects=()
for arg in "$@"; do
  IFS=';' read -ra parts <<<"$arg"
  objects+=("${parts[@]}")
done
for object in "${objects[@]}"; do
  case "$object" in
    *_avx2.cc.o) namespace='::avx2::' ;;
    *_avx512.cc.o) namespace='::avx512::' ;;
    *) continue ;;
  esac
  checked=$((checked + 1))
  symbols=$(nm -C --defined-only "$object") || { echo "isa_symbols: nm failed on $object"; exit 1; }
  # nm types W/V (weak), u (unique global), i (indirect function).
  bad=$(awk '$2 ~ /^[WVui]$/ { $1 = ""; $2 = ""; print }' <<<"$symbols" \
        | grep -v -F "$namespace" | grep -v -x -F '  DW.ref.__gxx_personality_v0')
  if [ -n "$bad" ]; then
    echo "isa_symbols: $object defines weak symbols outside $namespace:"
    echo "$bad"
    status=1
  fi
done
if [ "$checked" -eq 0 ]; then
  echo "isa_symbols: no ISA translation unit among the ${#objects[@]} objects given"
  exit 1
fi
[ $status -eq 0 ] && echo "isa_symbols: ok ($checked ISA objects)"
exit $status
