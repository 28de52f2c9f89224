pbac_add_test(train_test SRCS train_test.cc DEPS pbac::train LABELS train)
pbac_add_test(train_learning_test SRCS learning_test.cc DEPS pbac::train LABELS learning TIMEOUT 600)
pbac_add_test(train_run_config_test SRCS run_config_test.cc DEPS pbac::train LABELS train)
