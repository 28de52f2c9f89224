# apps/pbac's testable parts: the progress display (and the sweep's reading of its lines).
pbac_add_test(apps_progress_test SRCS progress_test.cc DEPS pbac_progress pbac::run LABELS apps)
