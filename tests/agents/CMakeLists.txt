file(GLOB PBAC_AGENT_TEST_LISTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cmake)
foreach(list ${PBAC_AGENT_TEST_LISTS})
  include(${list})
endforeach()
