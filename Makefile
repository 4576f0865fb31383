# The two README commands. `make render` and `make test` install what is missing (Debian 12),
# configure a Release build, build with -j2, then render the default scene / run every test.
BUILD   ?= build
JOBS    ?= 2
NATIVE  ?= ON
SCENE   ?= scenes/cornell_spheres.dae
CMAKE_FLAGS ?=

DEBS := cmake g++ make libxsimd-dev libtbb-dev libglm-dev libtinyobjloader-dev libstb-dev doctest-dev libpugixml-dev
SUDO := $(shell [ "$$(id -u)" = 0 ] || echo sudo)

.PHONY: deps configure build render test bench test-asan fuzz clean

deps:
	@missing=""; for p in $(DEBS); do dpkg-query -W -f='$${Status}' $$p 2>/dev/null | grep -q "install ok installed" || missing="$$missing $$p"; done; \
	if [ -n "$$missing" ]; then \
	  echo "Installing missing Debian packages:$$missing"; \
	  $(SUDO) apt-get update -qq && DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y -qq $$missing; \
	fi

configure: deps
	@cmake -S . -B $(BUILD) -DCMAKE_BUILD_TYPE=Release -DPT_NATIVE=$(NATIVE) $(CMAKE_FLAGS) > $(BUILD).configure.log 2>&1 || (cat $(BUILD).configure.log; exit 1)

build: configure
	cmake --build $(BUILD) -j $(JOBS)

render: build
	./$(BUILD)/pathtracer -t $(JOBS) -s 64 -l 4 -m 5 -r 480 360 -f cornell_spheres.png $(SCENE)

test: build
	cd $(BUILD) && ctest --output-on-failure -j $(JOBS)

bench: build
	./$(BUILD)/perf/bench_traverse
	./$(BUILD)/perf/bench_render

test-asan:
	$(MAKE) BUILD=build-asan CMAKE_FLAGS="-DPT_SANITIZE=ON -DPT_BUILD_PERF=OFF" test

clean:
	rm -rf build build-asan build.configure.log build-asan.configure.log
