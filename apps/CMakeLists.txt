add_subdirectory(pbac)
add_subdirectory(pbac-bench)
