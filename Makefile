# The two entry points of the README. Both install what is missing first (scripts/install_deps.sh).
#   make run   build Release and run the main job on the default task
#   make test  build Release and run the whole ctest suite
BUILD ?= build
BUILD_TYPE ?= Release
JOBS ?= $(shell nproc)
# The main job: PBAC (K = 10, crelu + LayerNorm, width 128 instead of 256 so that it finishes in
# a few minutes on 2 cores) on the DMC cartpole swing-up.
RUN_ARGS ?= --env-id cartpole-swingup --total-timesteps 20000 --training.warmup_steps 2000 \
            --training.eval_frequency 5000 --model.actor_hidden_dim 128 \
            --model.critic_hidden_dim 128 --system.threads $(JOBS)

.PHONY: deps configure build run test learn-check faults-check bench clean

deps:
	@bash scripts/install_deps.sh

configure: deps
	@cmake -S . -B $(BUILD) -DCMAKE_BUILD_TYPE=$(BUILD_TYPE)

build: configure
	@cmake --build $(BUILD) -j $(JOBS)

run: build
	$(BUILD)/apps/pbac/pbac train $(RUN_ARGS)

test: build
	ctest --test-dir $(BUILD) --output-on-failure -j $(JOBS) -LE '-long$$'

# Opt-in checks: learning at paper settings (label learning-long), 40 kill-and-resume points
# (label faults-long).
learn-check: build
	ctest --test-dir $(BUILD) --output-on-failure -L learning-long

faults-check: build
	ctest --test-dir $(BUILD) --output-on-failure -L faults-long

bench: build
	$(BUILD)/bench/pbac_micro_bench

clean:
	rm -rf $(BUILD)
