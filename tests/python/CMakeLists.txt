# The Python package against the C++ engine: bit-for-bit rollouts, determinism, autoreset, error
# mapping, a random-policy loop; load_policy against pbac eval --observations (pytest from
# Debian's python3-pytest; about 15 s).
add_executable(vec_env_reference vec_env_reference.cc)
target_link_libraries(vec_env_reference PRIVATE pbac::vecenv pbac::core)
pbac_set_warnings(vec_env_reference)
add_test(NAME python_test
         COMMAND ${Python3_EXECUTABLE} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR})
set_tests_properties(python_test PROPERTIES LABELS python TIMEOUT 300
  ENVIRONMENT "PYTHONPATH=${CMAKE_BINARY_DIR}/python;PBAC_VEC_ENV_REFERENCE=$<TARGET_FILE:vec_env_reference>;PBAC_BINARY=$<TARGET_FILE:pbac>")
add_test(NAME python_pip_install_test
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/pip_install_test.sh ${PROJECT_SOURCE_DIR}
                 ${CMAKE_BINARY_DIR} ${Python3_EXECUTABLE})
set_tests_properties(python_pip_install_test PROPERTIES LABELS python TIMEOUT 600)
