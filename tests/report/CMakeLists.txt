# The scipy references need Debian's interpreter (python3-scipy, python3-numpy), not whichever
# python3 comes first on PATH (a pyenv or venv one may lack them).
find_program(PBAC_TEST_PYTHON NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(NOT PBAC_TEST_PYTHON)
  find_program(PBAC_TEST_PYTHON NAMES python3 REQUIRED)
endif()
pbac_add_test(report_statistics_test SRCS statistics_test.cc DEPS pbac::report LABELS report)
target_compile_definitions(report_statistics_test PRIVATE
  PBAC_TEST_PYTHON="${PBAC_TEST_PYTHON}"
  PBAC_SCIPY_REFERENCE="${CMAKE_CURRENT_SOURCE_DIR}/scipy_reference.py")
# pbac report end to end over a tiny real sweep, numbers recomputed with scipy; bad inputs.
add_test(NAME report_test
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/report_test.sh $<TARGET_FILE:pbac> ${PBAC_TEST_PYTHON})
set_tests_properties(report_test PROPERTIES LABELS report TIMEOUT 300)
# The committed results (results/NAME/) regenerate from their runs' small files.
add_test(NAME report_results_test
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/results_test.sh ${PROJECT_SOURCE_DIR} $<TARGET_FILE:pbac>)
set_tests_properties(report_results_test PROPERTIES LABELS report TIMEOUT 300)
