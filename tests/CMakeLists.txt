# doctest suites, one executable per module/stage so ctest -j2 runs them side by side.
find_package(doctest REQUIRED)

# test_main.cpp, and the brute-force oracle the BVH and intersection tests check against.
add_library(pt_test_main OBJECT test_main.cpp brute_force_oracle.cpp)
target_link_libraries(pt_test_main PUBLIC pt_all doctest::doctest)
target_include_directories(pt_test_main PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})

set(PT_TEST_DEFS
    PT_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
    PT_SHARED_DIR="${CMAKE_SOURCE_DIR}/../shared"
    PT_PATHTRACER_BIN="$<TARGET_FILE:pathtracer>"
    PT_TRACE_RAYS_BIN="$<TARGET_FILE:trace_rays>")

# One precompiled header for the suites: doctest, the test helpers and the renderer's interface,
# which nearly every suite includes (3.5-4 s of parsing per suite). test_main.cpp does not use it:
# it includes doctest with its implementation switched on.
add_library(pt_test_pch OBJECT pch_anchor.cpp)
target_link_libraries(pt_test_pch PUBLIC pt_all doctest::doctest nlohmann_json::nlohmann_json)
target_compile_definitions(pt_test_pch PRIVATE ${PT_TEST_DEFS})
target_include_directories(pt_test_pch PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_precompile_headers(pt_test_pch PRIVATE ${PT_PCH_HEADERS} <doctest/doctest.h> <random> <fstream> <sstream>
                          "${CMAKE_CURRENT_SOURCE_DIR}/test_util.hpp" "${CMAKE_CURRENT_SOURCE_DIR}/render_util.hpp"
                          "${CMAKE_SOURCE_DIR}/src/render/stage_resources.hpp" "${CMAKE_SOURCE_DIR}/src/accel/accel.hpp")

function(pt_add_test name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE pt_test_main pt_all doctest::doctest nlohmann_json::nlohmann_json)
  target_compile_definitions(${name} PRIVATE ${PT_TEST_DEFS})
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_precompile_headers(${name} REUSE_FROM pt_test_pch)
  add_dependencies(${name} pathtracer trace_rays)
  add_test(NAME ${name} COMMAND ${name})
endfunction()

file(GLOB PT_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
list(REMOVE_ITEM PT_TEST_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/test_main.cpp)
foreach(src ${PT_TEST_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  pt_add_test(${name} ${src})
endforeach()

file(GLOB PT_ROBUST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/robustness/test_*.cpp)
foreach(src ${PT_ROBUST_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  pt_add_test(robust_${name} ${src})
endforeach()

# The sanitizer build skips test_bvh's sweep over the CS184 scenes and generated meshes (1e5 rays
# per scene take too long there), test_bvh_build and the kernel-choice cases of test_bvh_kernels,
# and runs the rest of test_bvh and its packet and stream cases.
if(PT_SANITIZE)
  add_test(NAME test_bvh_sanitized_subset COMMAND test_bvh "-tce=BVH equals brute force*")
  add_test(NAME test_bvh_kernels_sanitized_subset COMMAND test_bvh_kernels "-tc=packet*,stream*")
endif()

# Layering: every include in src/ stays within its layer's allowed set; the same check must refuse
# tests/layers_bad, whose scene file includes render.
add_test(NAME check_layers COMMAND ${CMAKE_COMMAND} -DSRC=${CMAKE_SOURCE_DIR}/src -P ${CMAKE_CURRENT_SOURCE_DIR}/check_layers.cmake)
add_test(NAME check_layers_refuses_upward_include
         COMMAND ${CMAKE_COMMAND} -DSRC=${CMAKE_CURRENT_SOURCE_DIR}/layers_bad -P ${CMAKE_CURRENT_SOURCE_DIR}/check_layers.cmake)
set_tests_properties(check_layers_refuses_upward_include PROPERTIES
                     PASS_REGULAR_EXPRESSION "1 include\\(s\\) run back up the layers:.*upward.hpp")

# The viewer's API test talks HTTP with cpp-httplib's client.
target_link_libraries(test_viewer_api PRIVATE PkgConfig::HTTPLIB)

# The viewer in a real browser: Debian's chromium, headless, driven by puppeteer-core, which
# `make test` installs into BUILD/viewer-test (npm). Not in the sanitizer build.
find_program(PT_NODE node)
if(PT_NODE AND NOT PT_SANITIZE)
  add_test(NAME viewer_browser
           COMMAND ${PT_NODE} ${CMAKE_SOURCE_DIR}/tests/viewer/browser_test.cjs ${CMAKE_BINARY_DIR}/viewer-test/node_modules
                   $<TARGET_FILE:pathtracer> ${CMAKE_SOURCE_DIR}/scenes/cornell_spheres.dae ${CMAKE_CURRENT_BINARY_DIR}/viewer-work)
endif()

# The tools refuse what they cannot mean (CLI11), naming the option.
add_test(NAME trace_rays_refuses_bad_args COMMAND trace_rays a.obj b.bin c.bin --streams sideways)
set_tests_properties(trace_rays_refuses_bad_args PROPERTIES PASS_REGULAR_EXPRESSION "--streams: Check sideways")
# (the benchmarks' own: perf/CMakeLists.txt)

# perf/soak.py in short: a progressive render with checkpoints, each resumed to the bytes of the
# uninterrupted render of its samples, and its peak RSS flat. Not in the sanitizer build, whose
# allocator quarantine grows the resident set by design.
find_package(Python3 COMPONENTS Interpreter)
if(Python3_Interpreter_FOUND AND NOT PT_SANITIZE)
  add_test(NAME soak_short
           COMMAND Python3::Interpreter ${CMAKE_SOURCE_DIR}/perf/soak.py --seconds 3 --size 48 36 --every 0.3 --cell 16 --rss-at 1
                   --out ${CMAKE_CURRENT_BINARY_DIR}/soak-short --pathtracer $<TARGET_FILE:pathtracer>
                   --scene ${CMAKE_SOURCE_DIR}/scenes/cornell_spheres.dae)
endif()

# MPI on loopback: pathtracer-mpi under mpirun (--allow-run-as-root: CI runs as root;
# --oversubscribe: 3 ranks on 2 cores).
if(PT_HAVE_MPI)
  pt_add_test(test_mpi ${CMAKE_CURRENT_SOURCE_DIR}/mpi/test_mpi.cpp)
  target_compile_definitions(test_mpi PRIVATE PT_MPIEXEC="${MPIEXEC_EXECUTABLE}"
                                              PT_PATHTRACER_MPI_BIN="$<TARGET_FILE:pathtracer-mpi>")
  add_dependencies(test_mpi pathtracer-mpi)
endif()
