add_subdirectory(core)
add_subdirectory(plot)
add_subdirectory(vecenv)
add_subdirectory(kernels)
add_subdirectory(agents)
add_test(NAME layering_test COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/layering_test.sh ${PROJECT_SOURCE_DIR})
if(PBAC_ENABLE_AVX2)
  add_test(NAME isa_symbols_test COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/isa_symbols_test.sh
           $<TARGET_OBJECTS:pbac_kernels> $<TARGET_OBJECTS:pbac_bench_lib>)
endif()
add_subdirectory(train)
add_subdirectory(modelio)
add_subdirectory(run)
add_subdirectory(report)
add_subdirectory(render)
add_subdirectory(apps)
add_test(NAME apps_cli_test COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/apps_cli_test.sh $<TARGET_FILE:pbac> ${PROJECT_SOURCE_DIR})
# tools/pbac_actor.py (numpy, /usr/bin/python3) against pbac eval --observations, every algorithm.
add_test(NAME actor_loader_test COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/tools/actor_loader_test.sh $<TARGET_FILE:pbac> ${PROJECT_SOURCE_DIR})
set_tests_properties(actor_loader_test PROPERTIES TIMEOUT 300)
# No bad input ends in exit 70 or a signal: every train key of every algorithm with bad values,
# paths, damaged run folders, sweep/report/eval/export/pbac-bench flags (about 800 inputs).
add_test(NAME bad_input_table_test COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/bad_input_table_test.sh
         $<TARGET_FILE:pbac> $<TARGET_FILE:pbac-bench>)
set_tests_properties(bad_input_table_test PROPERTIES TIMEOUT 600)
if(PBAC_PYTHON)
  add_subdirectory(python)
endif()
add_subdirectory(bench)
add_test(NAME pbac_bench_cli_test COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/bench/pbac_bench_cli_test.sh $<TARGET_FILE:pbac-bench>)
set_tests_properties(pbac_bench_cli_test PROPERTIES LABELS bench TIMEOUT 120)
# The libFuzzer targets built with clang in their own folder and run briefly (10 s each).
add_test(NAME fuzz_smoke_test
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/fuzz_smoke_test.sh ${PROJECT_SOURCE_DIR}
                 ${CMAKE_BINARY_DIR}/fuzz 10)
set_tests_properties(fuzz_smoke_test PROPERTIES LABELS fuzz TIMEOUT 900)
