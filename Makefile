# The two entry points of the README. Both install what is missing first (scripts/install_deps.sh).
#   make run   build Release and run the main job on the default task
#   make test  build Release and run the whole ctest suite
BUILD ?= build
BUILD_TYPE ?= Release
JOBS ?= $(shell nproc)
RUN_ARGS ?= --env hopper --num-envs 16 --threads $(JOBS) --steps 20000

.PHONY: deps configure build run test bench clean

deps:
	@bash scripts/install_deps.sh

configure: deps
	@cmake -S . -B $(BUILD) -DCMAKE_BUILD_TYPE=$(BUILD_TYPE)

build: configure
	@cmake --build $(BUILD) -j $(JOBS)

run: build
	$(BUILD)/apps/pbac/pbac rollout $(RUN_ARGS)

test: build
	ctest --test-dir $(BUILD) --output-on-failure -j $(JOBS)

bench: build
	$(BUILD)/bench/pbac_micro_bench

clean:
	rm -rf $(BUILD)
