# The Python package `pbac` (python/pbac) over the C++ engine, built with Debian's pybind11-dev
# and python3-dev. The build tree's python/ folder is importable:
#   PYTHONPATH=build/python /usr/bin/python3 -c "import pbac; print(pbac.envs())"
# `pip install --no-build-isolation .` builds the same through pyproject.toml and setup.py.
pybind11_add_module(_pbac MODULE module.cc policy.cc)
target_link_libraries(_pbac PRIVATE pbac::run pbac::vecenv pbac::core)
pbac_set_warnings(_pbac)
set(PBAC_PYTHON_DIR ${CMAKE_BINARY_DIR}/python/pbac)
set_target_properties(_pbac PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${PBAC_PYTHON_DIR})
file(GLOB PBAC_PYTHON_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/pbac/*.py)
set(PBAC_PYTHON_COPIES)
foreach(source ${PBAC_PYTHON_SOURCES})
  get_filename_component(name ${source} NAME)
  add_custom_command(OUTPUT ${PBAC_PYTHON_DIR}/${name}
                     COMMAND ${CMAKE_COMMAND} -E copy_if_different ${source} ${PBAC_PYTHON_DIR}/${name}
                     DEPENDS ${source})
  list(APPEND PBAC_PYTHON_COPIES ${PBAC_PYTHON_DIR}/${name})
endforeach()
add_custom_target(pbac_python_package ALL DEPENDS ${PBAC_PYTHON_COPIES})
add_dependencies(_pbac pbac_python_package)
