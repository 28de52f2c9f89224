# Helpers shared by every module's CMakeLists.txt.

# Opt-in global flags (never on by default: the default binary must run on any x86-64).
if(PBAC_NATIVE)
  add_compile_options(-march=native)
endif()
if(PBAC_SANITIZE)
  add_compile_options(-fsanitize=${PBAC_SANITIZE} -fno-omit-frame-pointer)
  add_link_options(-fsanitize=${PBAC_SANITIZE})
endif()

# Warnings are PRIVATE to our own targets and never reach consumers.
function(pbac_set_warnings target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic -Wshadow -Wconversion
                         -Wno-sign-conversion
                         -Wno-missing-field-initializers)
  if(PBAC_WERROR)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
endfunction()

# ISA flags go per translation unit: only the named files are compiled with AVX2/FMA, and the
# code in them is reached only through a dispatch chosen once from cpuid (core/cpu_features.h).
function(pbac_avx2_sources)
  set_source_files_properties(${ARGN} PROPERTIES COMPILE_OPTIONS "-mavx2;-mfma")
endfunction()
# core::Isa::kAvx512: F, BW, DQ, VL. -mprefer-vector-width=512: gcc's default for these flags is
# 256-bit auto-vectorization, which would leave half of each FMA unit idle in plain loops.
# -Wno-maybe-uninitialized: gcc 12 flags its own _mm512_undefined_ps() inside _mm512_max_ps and
# _mm512_sqrt_ps (a false positive of the intrinsics header, not of our code).
function(pbac_avx512_sources)
  set_source_files_properties(${ARGN} PROPERTIES COMPILE_OPTIONS
    "-mavx2;-mfma;-mavx512f;-mavx512bw;-mavx512dq;-mavx512vl;-mprefer-vector-width=512;-Wno-maybe-uninitialized")
endfunction()

# pbac_embed_text(<out_cc> <namespace> <symbol> <file>)
# Generates a .cc defining `extern const unsigned char <namespace>::<symbol>[]` (NUL-terminated)
# and `<symbol>_size` with the file's bytes, so
# models ship inside the binary and no path is opened at run time. Regenerated when the file changes.
function(pbac_embed_text out_cc namespace symbol file)
  set(out ${CMAKE_CURRENT_BINARY_DIR}/embedded/${symbol}.cc)
  add_custom_command(
    OUTPUT ${out}
    COMMAND ${CMAKE_COMMAND} -DIN=${file} -DOUT=${out} -DNAMESPACE=${namespace} -DSYMBOL=${symbol}
            -P ${PROJECT_SOURCE_DIR}/cmake/EmbedText.cmake
    DEPENDS ${file} ${PROJECT_SOURCE_DIR}/cmake/EmbedText.cmake
    COMMENT "Embedding ${file}")
  set(${out_cc} ${out} PARENT_SCOPE)
endfunction()

# pbac_add_test(<name> SRCS <files...> DEPS <targets...> [LABELS <labels...>] [TIMEOUT <s>])
# One gtest executable registered as one ctest test, run from the build folder.
function(pbac_add_test name)
  cmake_parse_arguments(T "" "TIMEOUT" "SRCS;DEPS;LABELS" ${ARGN})
  add_executable(${name} ${T_SRCS})
  target_link_libraries(${name} PRIVATE ${T_DEPS} GTest::gtest GTest::gtest_main)
  pbac_set_warnings(${name})
  add_test(NAME ${name} COMMAND ${name})
  if(NOT T_TIMEOUT)
    set(T_TIMEOUT 300)
  endif()
  set_tests_properties(${name} PROPERTIES TIMEOUT ${T_TIMEOUT} LABELS "${T_LABELS}")
endfunction()
