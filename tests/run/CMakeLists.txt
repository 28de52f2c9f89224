pbac_add_test(run_sweep_spec_test SRCS sweep_spec_test.cc DEPS pbac::run LABELS run)
pbac_add_test(run_config_test SRCS run_config_test.cc DEPS pbac::run LABELS run)
# pbac train killed (SIGTERM, SIGINT, SIGKILL) and resumed, damaged checkpoints, full disk,
# space pre-flight, changed config: 10 kill points by default, 40 under the opt-in label.
add_test(NAME run_resume_test
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/resume_test.sh $<TARGET_FILE:pbac> 10)
set_tests_properties(run_resume_test PROPERTIES LABELS run TIMEOUT 600)
add_test(NAME run_resume_long_test
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/resume_test.sh $<TARGET_FILE:pbac> 40)
set_tests_properties(run_resume_long_test PROPERTIES LABELS faults-long TIMEOUT 1800)
# pbac sweep end to end: real pbac train processes (pendulum), stop and continue, a killed run,
# two writers of one run folder.
add_test(NAME run_sweep_test
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/sweep_test.sh $<TARGET_FILE:pbac>)
set_tests_properties(run_sweep_test PROPERTIES LABELS run TIMEOUT 600)
# pbac sweep --executor slurm on a real one-node Slurm started by the test (slurm-wlm, munge).
add_test(NAME run_slurm_test
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/slurm_test.sh $<TARGET_FILE:pbac>)
set_tests_properties(run_slurm_test PROPERTIES LABELS run TIMEOUT 600 RUN_SERIAL TRUE)
# Every experiments/*.toml expands with --dry-run to the runs its grid holds (nothing runs).
find_program(PBAC_EXPERIMENTS_PYTHON NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH)
add_test(NAME run_experiments_test
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/experiments_test.sh ${PROJECT_SOURCE_DIR}
                 $<TARGET_FILE:pbac> ${PBAC_EXPERIMENTS_PYTHON})
set_tests_properties(run_experiments_test PROPERTIES LABELS run TIMEOUT 300)
