# pbac::agents: replay buffer, critic ensembles, actor heads, one file per algorithm.
# Depends on kernels and core, never on vecenv or MuJoCo: agent tests run on synthetic batches.
file(GLOB PBAC_AGENT_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
add_library(pbac_agents STATIC ${PBAC_AGENT_SOURCES})
add_library(pbac::agents ALIAS pbac_agents)
target_link_libraries(pbac_agents PUBLIC pbac::kernels pbac::core)
pbac_set_warnings(pbac_agents)
add_subdirectory(train)
