# A thin front over CMake. `make test` and `make run` each work as the only command on a fresh
# Debian 12 machine: they install what is missing (deps), build (Release, ccache, -j2), then act.
BUILD ?= build
JOBS ?= 2
# Debian packages the build needs; `make deps` installs those that are missing. libatlas3-base:
# Ipopt's MUMPS factorizes on whatever BLAS the alternatives select; measured on the flat and
# pallet NLPs (stride plan, 3 runs each), ATLAS 20.6 ms per iteration against 22-24 ms for the
# reference BLAS and 21-28 ms (noisy) for OpenBLAS serial, and Debian's alternatives prefer ATLAS
# once it is installed. libceres-dev: the estimator's fixed-lag smoother (docs/estimator.md).
# libapriltag-dev: AprilTag 3, the pallet's tags (docs/vision.md); libpng-dev: the camera frames
# stride detect reads and the run directory keeps.
DEB_PACKAGES := cmake g++ make pkg-config ccache libeigen3-dev libyaml-cpp-dev libtinyxml2-dev libsuitesparse-dev \
                libgtest-dev libgmock-dev libode-dev gnuplot-nox coinor-libipopt-dev \
                libatlas3-base libceres-dev libapriltag-dev libpng-dev
# make package (CPack DEB): dpkg-shlibdeps computes the package's Depends; systemd's
# systemd-analyze verifies the unit in the package test.
DEB_PACKAGES += dpkg-dev systemd
# make test-socketcan (also in make test): Debian's kernel with its vcan/can modules, booted in
# qemu with a busybox initramfs. Heavy (linux-image-amd64 about 400 MB installed, qemu-system-x86
# with its firmware about 60 MB) but make test runs it, so make deps installs it like the rest.
DEB_PACKAGES += qemu-system-x86 linux-image-amd64 busybox-static cpio

.PHONY: all deps configure build test test-socketcan package run bench check eval fig5 fuzz clean format

all: build

deps:
	@missing=$$(for p in $(DEB_PACKAGES); do \
	    dpkg-query -W -f='$${Status}\n' $$p 2>/dev/null | grep -q '^install ok installed' || echo $$p; \
	  done); \
	if [ -z "$$missing" ]; then echo "make deps: all $(words $(DEB_PACKAGES)) packages present"; exit 0; fi; \
	echo "make deps: installing" $$missing; \
	sudo=; [ "$$(id -u)" -eq 0 ] || sudo=sudo; \
	$$sudo apt-get update -q && \
	DEBIAN_FRONTEND=noninteractive $$sudo apt-get install -y -q --no-install-recommends $$missing

configure: deps
	@[ -f $(BUILD)/CMakeCache.txt ] || cmake -S . -B $(BUILD) -DCMAKE_BUILD_TYPE=Release

build: configure
	cmake --build $(BUILD) -j$(JOBS)

test: build
	cd $(BUILD) && ctest --output-on-failure -j$(JOBS)

# The SocketCAN path on a real kernel: Debian's kernel in qemu (no KVM), vcan0..vcan3, the
# SocketCAN tests and stride run --target robot against stride sim-serve for 10 s (about 2 min
# here, so it is also one of make test's ctests: docs/robot.md).
test-socketcan: build
	test/qemu/socketcan.sh $(BUILD)

# The Debian package: build/stride_<version>_amd64.deb (docs/robot.md, "Running on the robot").
package: build
	cmake --build $(BUILD) --target package

# The main job on the simulation target: the robot stands up in front of the double pallet, sees
# its tags, plans the walk from the learned guess, climbs it on its estimator, replanning at 5 Hz.
run: build
	$(BUILD)/stride run --scenario double_pallet

bench: build
	$(BUILD)/stride bench model

# The paper's Fig. 7 on the held-out seed 1001: 100 tasks per terrain, each initializer, caps 0 to
# 100 iterations, walked in simulation (build/eval/<env>/fig7.png, eval.json; about an hour per
# pallet terrain on 2 cores; resumable).
# Then the main job's suite: the double pallet seen by the camera, learned at 5 iterations, under
# each disturbance, open loop and replanning at 5 Hz side by side (build/eval/main_job).
EVAL_TASKS ?= 100
eval: build
	for env in single_pallet double_pallet flat; do \
	  $(BUILD)/stride eval --env $$env --tasks $(EVAL_TASKS) --seed 1001 --jobs $(JOBS) --out $(BUILD)/eval/$$env || exit 1; \
	done
	$(BUILD)/stride eval --env double_pallet --tasks $(EVAL_TASKS) --seed 1001 --jobs $(JOBS) --iterations 5 \
	  --init learned --obstacle-source apriltag --disturbances none,push,sighting,wet_box,drops --replan off,5 \
	  --out $(BUILD)/eval/main_job

# The paper's Fig. 5 on this machine: the single-pallet climb planned without and with the
# analytic costs, contact forces and base angular velocity side by side (build/fig5/fig5.png).
FIG5_TASK ?= -1.0,0.0,0.0
fig5: build
	mkdir -p $(BUILD)/fig5
	$(BUILD)/stride plan --env single_pallet --task $(FIG5_TASK) --no-costs --json --out $(BUILD)/fig5/no_costs > $(BUILD)/fig5-no_costs.json || true
	$(BUILD)/stride plan --env single_pallet --task $(FIG5_TASK) --json --out $(BUILD)/fig5/costs > $(BUILD)/fig5-costs.json
	gnuplot -e "d='$(BUILD)/fig5'" sim/fig5.gp
	@echo "wrote $(BUILD)/fig5/fig5.png"

check: build
	$(BUILD)/stride check --board boards/anymal_c --calib calib/anymal_c_sim

# libFuzzer on the CAN receive path (reply decoder, bus schedule, candump parser), with ASan and
# UBSan; needs clang (Debian's clang package). Not part of `make test`: it runs FUZZ_SECONDS.
FUZZ_SECONDS ?= 30
fuzz:
	@command -v clang++ >/dev/null || { echo "make fuzz: clang++ not found (apt-get install clang)"; exit 1; }
	mkdir -p $(BUILD)/fuzz_corpus
	clang++ -std=c++20 -g -O1 -fsanitize=fuzzer,address,undefined -Iinclude \
	  test/can/fuzz_reply_decoder.cpp src/can/protocol.cpp src/can/bus_schedule.cpp \
	  src/can/candump_log.cpp -o $(BUILD)/fuzz_reply_decoder
	$(BUILD)/fuzz_reply_decoder -max_total_time=$(FUZZ_SECONDS) -max_len=512 $(BUILD)/fuzz_corpus

format:
	clang-format -i $$(git ls-files '*.cpp' '*.hpp')

clean:
	rm -rf $(BUILD)
