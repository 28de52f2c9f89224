#!/usr/bin/env bash
# Dependency direction: core <- kernels <- agents <- train <- run; core <- vecenv <- train;
# agents <- modelio <- run (safetensors); kernels, vecenv <- provenance <- run, bench (what
# produced a result, without the trainer); train <- report (train's statistics only); core <- plot
# (figures: usable by every module above core, depending on none of them).
# Fails if a module includes a header of a module it must not depend on, or another module's
# internal/ headers.
set -u
root="$1"
status=0
check() {  # check <module> <forbidden module...>
  local module=$1; shift
  [ -d "$root/$module" ] || return 0
  for other in "$@"; do
    if hits=$(grep -rnE "#include \"$other/" "$root/$module" --include='*.h' --include='*.cc' --include='*.inc' ${EXCLUDE:+--exclude-dir=$EXCLUDE}); then
      echo "layering: $module must not include $other/:"; echo "$hits"; status=1
    fi
  done
}
check core kernels vecenv plot render agents modelio provenance train run report apps bench python
check plot kernels vecenv render agents modelio provenance train run report apps bench python
check kernels vecenv render agents modelio provenance train run report apps bench python
check vecenv kernels render agents modelio provenance train run report apps bench python
check render kernels vecenv agents modelio provenance train run report apps bench python
check provenance render agents modelio train run report apps bench python
# agents/train is the one place where agents and vecenv meet.
EXCLUDE=train check agents vecenv modelio provenance run report apps bench python
check modelio vecenv provenance agents/train run report apps bench python
check agents/train modelio provenance run report apps bench python
check run report apps bench python
check report run vecenv kernels modelio provenance apps bench python
# The benchmarks measure the kernels, agents and envs; the training measurement is pbac-bench's.
check bench agents/train run report apps python
for module in core kernels vecenv plot agents modelio provenance train run report apps bench tests; do
  [ -d "$root/$module" ] || continue
  if hits=$(grep -rnE '#include "[a-z_]+/internal/' "$root/$module" | grep -v "#include \"$module/internal/"); then
    echo "layering: $module uses another module's internal headers:"; echo "$hits"; status=1
  fi
done
# ISA code stays in its translation units (tests/isa_symbols_test.sh checks the objects): SIMD
# intrinsics only in files named for an ISA and their Simd headers, and the shared bodies
# (kernels/simd/*.inc, included inside an ISA namespace) include nothing themselves.
src_dirs=("$root"/core "$root"/kernels "$root"/vecenv "$root"/plot "$root"/agents "$root"/modelio \
          "$root"/provenance "$root"/run "$root"/report \
          "$root"/apps "$root"/bench "$root"/render "$root"/python)
if hits=$(grep -rln --include='*.h' --include='*.cc' --include='*.inc' -E '#include <(immintrin|x86intrin)\.h>' \
            "${src_dirs[@]}" 2>/dev/null | grep -vE '(_avx2\.cc|_avx512\.cc|/simd_avx2\.h|/simd_avx512\.h)$'); then
  echo "layering: SIMD intrinsics outside the ISA translation units:"; echo "$hits"; status=1
fi
if hits=$(grep -ln '^[[:space:]]*#[[:space:]]*include' "$root"/kernels/simd/*.inc 2>/dev/null); then
  echo "layering: an ISA body (.inc) includes a header (it is included inside a namespace):"; echo "$hits"; status=1
fi
if hits=$(grep -rln --include='*.h' --include='*.cc' '#include <Eigen/' "${src_dirs[@]}" "$root"/tests 2>/dev/null); then
  echo "layering: Eigen is not a dependency (the GEMM is kernels/gemm.h):"; echo "$hits"; status=1
fi
[ $status -eq 0 ] && echo "layering: ok"
exit $status
