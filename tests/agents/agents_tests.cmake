# Replay buffer: ring order, keep mask, sampling, validation, restore (well under 1 s).
pbac_add_test(agents_replay_buffer_test SRCS replay_buffer_test.cc DEPS pbac::agents LABELS agents)
# PBAC agent: update math against double-precision references, head schedule, evaluation,
# switches, determinism, divergence (well under 1 s).
pbac_add_test(agents_pbac_test SRCS pbac_test.cc DEPS pbac::agents LABELS agents)
# SAC and REDQ agents: update math against double-precision references, member draws, policy
# delay, evaluation, determinism, checkpoints, divergence, config validation (well under 1 s).
pbac_add_test(agents_sac_test SRCS sac_test.cc DEPS pbac::agents LABELS agents)
