add_subdirectory(core)
add_subdirectory(vecenv)
add_test(NAME layering_test COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/layering_test.sh ${PROJECT_SOURCE_DIR})
