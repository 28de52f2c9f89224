# Replay buffer: ring order, keep mask, sampling, validation, restore (well under 1 s).
pbac_add_test(agents_replay_buffer_test SRCS replay_buffer_test.cc DEPS pbac::agents LABELS agents)
# PBAC agent: update math against double-precision references, head schedule, evaluation,
# switches, determinism, divergence (well under 1 s).
pbac_add_test(agents_pbac_test SRCS pbac_test.cc DEPS pbac::agents LABELS agents)
# SAC and REDQ agents: update math against double-precision references, member draws, policy
# delay, evaluation, determinism, checkpoints, divergence, config validation (well under 1 s).
pbac_add_test(agents_sac_test SRCS sac_test.cc DEPS pbac::agents LABELS agents)
# TD3 agent: update math against double-precision references (smoothed target, first-critic
# actor loss, policy delay, Polyak), acting, determinism, checkpoints, divergence, config (< 1 s).
pbac_add_test(agents_td3_test SRCS td3_test.cc DEPS pbac::agents LABELS agents)
# DRND agent: the §5 bonus test vector, the bonus-penalized target and the predictor step against
# double-precision references, metrics, determinism, checkpoints (well under 1 s).
pbac_add_test(agents_drnd_test SRCS drnd_test.cc DEPS pbac::agents LABELS agents)
# BootDQN-P agent: priors in every critic pass, per-head targets, bootstrap mask, masked loss and
# the prior-including actor step against double-precision references, head schedule, evaluation,
# determinism, checkpoints (well under 1 s).
pbac_add_test(agents_bootdqnp_test SRCS bootdqnp_test.cc DEPS pbac::agents LABELS agents)
# BEN agent: noisy target, Gaussian-member moments, masked KL + consistency loss, critic and actor
# steps against double-precision references and finite differences, switches, acting,
# evaluation, determinism, checkpoints, divergence, config (well under 1 s).
pbac_add_test(agents_ben_test SRCS ben_test.cc DEPS pbac::agents LABELS agents)
# SUNRISE agent: insertion masks, weighted masked backups, per-member actor and log α steps
# against double-precision references, UCB and per-episode acting, evaluation, determinism,
# checkpoints, divergence (well under 1 s).
pbac_add_test(agents_sunrise_test SRCS sunrise_test.cc DEPS pbac::agents LABELS agents)
# No operator new inside whole updates of any algorithm on one thread, every ISA (well under 1 s).
pbac_add_test(agents_update_allocation_test SRCS update_allocation_test.cc DEPS pbac::bench
              LABELS agents)
foreach(isa scalar avx2 avx512)
  add_test(NAME agents_update_allocation_test_${isa}
           COMMAND ${PROJECT_SOURCE_DIR}/tests/kernels/run_on_isa.sh ${isa}
                   $<TARGET_FILE:agents_update_allocation_test>)
  set_tests_properties(agents_update_allocation_test_${isa} PROPERTIES LABELS agents TIMEOUT 300
                       SKIP_RETURN_CODE 77)
endforeach()
