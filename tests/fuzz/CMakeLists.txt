# libFuzzer targets (PBAC_FUZZ=ON, clang only): the checkpoint reader and the settings parser.
# tests/fuzz/fuzz_smoke_test.sh builds them in their own build folder and runs each briefly.
foreach(target fuzz_checkpoint_reader fuzz_settings)
  add_executable(${target} ${target}.cc)
  target_link_libraries(${target} PRIVATE pbac::core)
  target_link_options(${target} PRIVATE -fsanitize=fuzzer)
endforeach()
