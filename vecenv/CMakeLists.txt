# pbac::vecenv: tasks (one file each, listed in tasks/tasks.inc), MuJoCo setup and the VecEnv.
# MuJoCo links here and nowhere else. Every models/*.xml is embedded as models::<stem>_xml.
file(GLOB PBAC_MODEL_FILES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/models/*.xml)
set(PBAC_EMBEDDED_MODELS)
foreach(model ${PBAC_MODEL_FILES})
  get_filename_component(stem ${model} NAME_WE)
  pbac_embed_text(embedded_cc pbac::vecenv::models ${stem}_xml ${model})
  list(APPEND PBAC_EMBEDDED_MODELS ${embedded_cc})
endforeach()

file(GLOB PBAC_TASK_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/tasks/*.cc)
add_library(pbac_vecenv STATIC
  mujoco_model.cc
  mujoco_task.cc
  registry.cc
  reward_terms.cc
  vec_env.cc
  ${PBAC_TASK_SOURCES}
  ${PBAC_EMBEDDED_MODELS})
add_library(pbac::vecenv ALIAS pbac_vecenv)
target_link_libraries(pbac_vecenv PUBLIC pbac::core mujoco::mujoco)
pbac_set_warnings(pbac_vecenv)
