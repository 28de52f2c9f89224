pbac_add_test(train_test SRCS train_test.cc DEPS pbac::run LABELS train)
pbac_add_test(train_learning_test SRCS learning_test.cc DEPS pbac::train LABELS learning TIMEOUT 600)
set_tests_properties(train_learning_test PROPERTIES
                     ENVIRONMENT GTEST_FILTER=-LearningLong*)
# Opt-in long learning check (`make learn-check`); excluded from `make test`.
add_test(NAME train_learning_long_test COMMAND train_learning_test
         --gtest_filter=LearningLong*)
set_tests_properties(train_learning_long_test PROPERTIES LABELS learning-long TIMEOUT 7200)
# The memory estimate against what the agents and the trainer allocate (mallinfo2), every
# algorithm at three sizes, and the refusal before allocating (a few seconds).
pbac_add_test(train_memory_estimate_test SRCS memory_estimate_test.cc DEPS pbac::run LABELS train)
# The exploration diagnostics: task projections, ensemble spread, counters and cells.
pbac_add_test(train_diagnostics_test SRCS diagnostics_test.cc DEPS pbac::train LABELS train)
# training.stop_when_solved through pbac train and pbac sweep: bad values, the success records of
# a metaworld-reach run, a solved run left alone by --resume auto and counted done by a sweep.
add_test(NAME train_stop_when_solved_test
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/stop_when_solved_test.sh $<TARGET_FILE:pbac>)
set_tests_properties(train_stop_when_solved_test PROPERTIES LABELS train TIMEOUT 120)
