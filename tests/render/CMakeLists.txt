# pbac render: MP4 (ffprobe) and PNG output, returns equal to pbac eval's, EGL and OSMesa, the
# refusals (about 20 s).
add_test(NAME render_test COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/render_test.sh $<TARGET_FILE:pbac>)
set_tests_properties(render_test PROPERTIES LABELS render TIMEOUT 300)
