pbac_add_test(vecenv_hopper_test SRCS hopper_test.cc DEPS pbac::vecenv LABELS vecenv)
pbac_add_test(vecenv_cartpole_test SRCS cartpole_test.cc DEPS pbac::vecenv LABELS vecenv)
pbac_add_test(vecenv_reward_terms_test SRCS reward_terms_test.cc DEPS pbac::vecenv LABELS vecenv)
pbac_add_test(vecenv_vec_env_test SRCS vec_env_test.cc DEPS pbac::vecenv LABELS vecenv)
