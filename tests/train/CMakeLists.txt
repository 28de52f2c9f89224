pbac_add_test(train_test SRCS train_test.cc DEPS pbac::train LABELS train)
pbac_add_test(train_learning_test SRCS learning_test.cc DEPS pbac::train LABELS learning TIMEOUT 600)
set_tests_properties(train_learning_test PROPERTIES
                     ENVIRONMENT GTEST_FILTER=-LearningLong.*)
# Opt-in long learning check (`make learn-check`); excluded from `make test`.
add_test(NAME train_learning_long_test COMMAND train_learning_test
         --gtest_filter=LearningLong.*)
set_tests_properties(train_learning_long_test PROPERTIES LABELS learning-long TIMEOUT 3600)
pbac_add_test(train_run_config_test SRCS run_config_test.cc DEPS pbac::train LABELS train)
pbac_add_test(train_safetensors_test SRCS safetensors_test.cc DEPS pbac::train LABELS train)
