add_subdirectory(pbac)
