# pbac::plot with the real interpreter (matplotlib): each PNG decoded with zlib and checked.
pbac_add_test(plot_test SRCS plot_test.cc DEPS pbac::plot ZLIB::ZLIB LABELS plot)
