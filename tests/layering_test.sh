#!/usr/bin/env bash
# Dependency direction: core <- kernels <- agents <- train <- run; core <- vecenv <- train;
# train <- report (train's statistics only); core <- plot (figures: usable by every module above
# core, depending on none of them).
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
check core kernels vecenv plot render agents train run report apps bench python
check plot kernels vecenv render agents train run report apps bench python
check kernels vecenv render agents train run report apps bench python
check vecenv kernels render agents train run report apps bench python
check render kernels vecenv agents train run report apps bench python
# agents/train is the one place where agents and vecenv meet.
EXCLUDE=train check agents vecenv run report apps bench python
check agents/train run report apps bench python
check run report apps bench python
check report run vecenv kernels apps bench python
for module in core kernels vecenv plot agents train run report apps bench tests; do
  [ -d "$root/$module" ] || continue
  if hits=$(grep -rnE '#include "[a-z_]+/internal/' "$root/$module" | grep -v "#include \"$module/internal/"); then
    echo "layering: $module uses another module's internal headers:"; echo "$hits"; status=1
  fi
done
# Eigen's GEMM templates are weak symbols: instantiated under two ISA flag sets, the linker may
# mix them. Only files compiled with -mavx2 -mfma may include Eigen.
if hits=$(grep -rln --include='*.h' --include='*.cc' --include='*.inc' '#include <Eigen/' "$root"/core "$root"/kernels "$root"/vecenv "$root"/plot "$root"/agents \
            "$root"/run "$root"/report "$root"/apps "$root"/bench "$root"/tests 2>/dev/null | grep -vE '_avx2\.cc$'); then
  echo "layering: Eigen included outside the AVX2 translation units:"; echo "$hits"; status=1
fi
[ $status -eq 0 ] && echo "layering: ok"
exit $status
