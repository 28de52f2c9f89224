# Unit tests for pbac::core (each executable runs in well under 2 s).
pbac_add_test(core_rng_test SRCS rng_test.cc DEPS pbac::core LABELS core)
pbac_add_test(core_parallel_test SRCS parallel_test.cc DEPS pbac::core LABELS core)
pbac_add_test(core_error_test SRCS error_test.cc DEPS pbac::core LABELS core)
pbac_add_test(core_strings_test SRCS strings_test.cc DEPS pbac::core LABELS core)
pbac_add_test(core_cpu_features_test SRCS cpu_features_test.cc DEPS pbac::core LABELS core)
pbac_add_test(core_util_test SRCS util_test.cc DEPS pbac::core LABELS core)
pbac_add_test(core_settings_test SRCS settings_test.cc DEPS pbac::core LABELS core)
pbac_add_test(core_checkpoint_file_test SRCS checkpoint_file_test.cc DEPS pbac::core ZLIB::ZLIB LABELS core)
