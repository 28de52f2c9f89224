# libFuzzer targets (PBAC_FUZZ=ON, clang only): the checkpoint reader, the settings parser and
# the safetensors reader. tests/fuzz/fuzz_smoke_test.sh builds them in their own build folder and
# runs each briefly.
foreach(target fuzz_checkpoint_reader fuzz_settings fuzz_safetensors_reader)
  add_executable(${target} ${target}.cc)
  target_link_libraries(${target} PRIVATE pbac::core)
  target_link_options(${target} PRIVATE -fsanitize=fuzzer)
endforeach()
# The safetensors reader is one translation unit over pbac::core: compiled in directly, so the
# fuzz build does not instrument the whole training library.
target_sources(fuzz_safetensors_reader PRIVATE ${PROJECT_SOURCE_DIR}/modelio/safetensors_file.cc)
