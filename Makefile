# The two README commands. `make render` and `make test` install what is missing (Debian 12),
# configure a Release build, build with -j2, then render the default scene / run every test.
BUILD   ?= build
JOBS    ?= 2
NATIVE  ?= ON
SCENE   ?= scenes/cornell_spheres.dae
CMAKE_FLAGS ?=

DEBS := cmake g++ make libxsimd-dev libtbb-dev libglm-dev libtinyobjloader-dev libstb-dev doctest-dev libpugixml-dev libcli11-dev nlohmann-json3-dev libopenexr-dev openmpi-bin libopenmpi-dev python3 libcpp-httplib-dev chromium
# The viewer's browser test: puppeteer-core from npm (no browser download: it drives Debian's chromium).
PUPPETEER := puppeteer-core@22.15.0
SUDO := $(shell [ "$$(id -u)" = 0 ] || echo sudo)

.PHONY: deps configure build render test bench test-asan fuzz format-deps format format-check clean

deps:
	@missing=""; for p in $(DEBS); do dpkg-query -W -f='$${Status}' $$p 2>/dev/null | grep -q "install ok installed" || missing="$$missing $$p"; done; \
	command -v node >/dev/null && command -v npm >/dev/null || missing="$$missing nodejs npm"; \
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
	@[ -d $(BUILD)/viewer-test/node_modules/puppeteer-core ] || { echo "Installing $(PUPPETEER) for the viewer's browser test"; \
	  npm install --no-audit --no-fund --silent --prefix $(BUILD)/viewer-test $(PUPPETEER); }
	cd $(BUILD) && ctest --output-on-failure -j $(JOBS)

bench: build
	./$(BUILD)/perf/bench_traverse
	./$(BUILD)/perf/bench_render

# AddressSanitizer + UndefinedBehaviorSanitizer build of the suite. The 1e7-triangle memory case
# and the 23-scene BVH-vs-brute-force sweep are left to the Release run (ASan makes them minutes).
test-asan: deps
	@cmake -S . -B build-asan -DCMAKE_BUILD_TYPE=RelWithDebInfo -DPT_SANITIZE=ON -DPT_BUILD_PERF=OFF -DPT_NATIVE=$(NATIVE) $(CMAKE_FLAGS) > build-asan.configure.log 2>&1 || (cat build-asan.configure.log; exit 1)
	cmake --build build-asan -j $(JOBS)
	cd build-asan && ASAN_OPTIONS=detect_leaks=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 ctest --output-on-failure -j $(JOBS) -E 'robust_test_memory|^test_bvh$$|^test_bvh_build$$|^test_bvh_kernels$$'

# .clang-format over the C++ sources: `make format` rewrites them, `make format-check` lists
# the files that differ and fails (.ci/run calls it).
FORMAT_FILES = $(shell git ls-files 'src/*.cpp' 'src/*.hpp' 'tests/*.cpp' 'tests/*.hpp' 'perf/*.cpp' 'perf/*.hpp')
format-deps:
	@dpkg-query -W -f='$${Status}' clang-format 2>/dev/null | grep -q "install ok installed" || { echo "Installing clang-format"; $(SUDO) apt-get update -qq && DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y -qq clang-format; }
format: format-deps
	clang-format -i $(FORMAT_FILES)
format-check: format-deps
	@bad=$$(for f in $(FORMAT_FILES); do clang-format --dry-run --Werror $$f > /dev/null 2>&1 || echo "  $$f"; done); \
	if [ -n "$$bad" ]; then echo "Not formatted as .clang-format says (make format):"; echo "$$bad"; exit 1; fi; \
	echo "format-check: every C++ source follows .clang-format"

# libFuzzer (clang) on the COLLADA loader, the OBJ loader and the camera-settings parser, each for
# FUZZ_SECONDS; seeds are the CS184 scenes and tests/fuzz/regressions. Crashes land in build-fuzz/.
FUZZ_SECONDS ?= 60
fuzz:
	@for p in clang libclang-rt-14-dev; do dpkg-query -W -f='$${Status}' $$p 2>/dev/null | grep -q "install ok installed" || { echo "Installing $$p"; $(SUDO) apt-get install -y -qq $$p; }; done
	@CXX=clang++ cmake -S . -B build-fuzz -DCMAKE_BUILD_TYPE=RelWithDebInfo -DPT_FUZZ=ON -DPT_NATIVE=$(NATIVE) > build-fuzz.configure.log 2>&1 || (cat build-fuzz.configure.log; exit 1)
	cmake --build build-fuzz -j $(JOBS) --target fuzz_dae fuzz_obj fuzz_camera
	@mkdir -p build-fuzz/corpus/dae build-fuzz/corpus/obj build-fuzz/corpus/camera
	@cp -n tests/fuzz/regressions/dae/* scenes/*.dae build-fuzz/corpus/dae/ 2>/dev/null || true
	@cp -n ../shared/scenes/cs184/simple/*.dae build-fuzz/corpus/dae/ 2>/dev/null || true
	@cp -n tests/fuzz/regressions/obj/* build-fuzz/corpus/obj/ 2>/dev/null || true
	@cp -n tests/fuzz/regressions/camera/* build-fuzz/corpus/camera/ 2>/dev/null || true
	cd build-fuzz && for t in dae obj camera; do \
	  ./tests/fuzz/fuzz_$$t -max_total_time=$(FUZZ_SECONDS) -timeout=10 -rss_limit_mb=4096 -max_len=65536 -artifact_prefix=fuzz_$$t- corpus/$$t || exit 1; \
	done

clean:
	rm -rf build build-asan build-fuzz build*.configure.log
