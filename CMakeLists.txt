cmake_minimum_required(VERSION 3.20)
project(pathtracer CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

option(PT_NATIVE "Compile for the host CPU (-march=native)" ON)
option(PT_SANITIZE "Build with AddressSanitizer + UndefinedBehaviorSanitizer" OFF)
option(PT_BUILD_TESTS "Build the doctest suite" ON)
option(PT_BUILD_PERF "Build the benchmarks in perf/" ON)
option(PT_FUZZ "Build the libFuzzer targets (clang) instead of tests and benchmarks" OFF)
option(PT_WERROR "Treat the enabled warnings as errors (.ci/run builds with it)" OFF)
set(PT_NODE_WIDTH "" CACHE STRING "BVH children per node, 4 or 8 (empty: 8 where the build targets AVX, else 4)")
if(PT_NODE_WIDTH)
  if(NOT PT_NODE_WIDTH MATCHES "^(4|8)$")
    message(FATAL_ERROR "PT_NODE_WIDTH is 4 or 8, not '${PT_NODE_WIDTH}'")
  endif()
  add_compile_definitions(PT_NODE_WIDTH=${PT_NODE_WIDTH})
endif()

set(CMAKE_CXX_FLAGS_RELEASE "-O3")
# No FMA contraction anywhere: the watertight edge functions and the RAYS.md generator rely on
# exact a*b - c*d evaluation, and results must not depend on what the compiler chose to fuse.
# No errno from math calls (nothing reads it): sqrt is then one instruction, and loops that take
# square roots (the shade stage's batches) vectorize.
# No floating-point traps (nothing enables them): g++ may then compute both arms of a select that
# divides, so the shade stage's loops with a guarded division (the MIS weight, the surface points,
# the ray offsets) vectorize too. Every operation still rounds as IEEE 754 says: films are
# bit-identical with and without it (what it saves: perf/README.md).
set(PT_FP_FLAGS -ffp-contract=off -fno-math-errno -fno-trapping-math)
add_compile_options(${PT_FP_FLAGS} -Wall -Wextra -Wno-unused-parameter)
if(PT_WERROR)
  add_compile_options(-Werror)
endif()
if(PT_NATIVE)
  add_compile_options(-march=native)
endif()
if(PT_FUZZ)
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer -g)
  add_compile_definitions(PT_NO_FORCEINLINE)  # core/macros.hpp
  add_link_options(-fsanitize=address,undefined)
  set(PT_BUILD_TESTS OFF)
  set(PT_BUILD_PERF OFF)
endif()
if(PT_SANITIZE OR CMAKE_BUILD_TYPE STREQUAL "Debug")
  add_compile_definitions(PT_DEBUG_CHECKS)  # PT_DEBUG_ASSERT (core/macros.hpp)
endif()
if(PT_SANITIZE)
  # -O1 with line tables only (-g1), and no forced inlining (core/macros.hpp): instrumented code
  # compiles in a fraction of the time (integrator.cpp 25 s against 70 s at -O2 -g, trace_rays.cpp
  # 31 s against 222 s), and the reports still name file and line.
  set(CMAKE_CXX_FLAGS_RELWITHDEBINFO "-O1 -g1 -DNDEBUG")
  add_compile_definitions(PT_NO_FORCEINLINE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

include(third_party/deps.cmake)

# One library per layer (DESIGN.md): core <- scene <- accel <- render <- io <- app. Each links
# only the layers it may use; tests/check_layers.cmake fails on an include that runs back up.
# Every layer compiles with one precompiled header of the standard and third-party headers the
# layers share (none of the project's own, so it cannot carry an upper layer's declarations down):
# their parse was about 2 s of every translation unit.
set(PT_PCH_HEADERS <algorithm> <atomic> <chrono> <cmath> <cstdint> <cstdio> <cstring> <functional> <limits> <memory>
                   <mutex> <string> <utility> <vector> <glm/glm.hpp> <xsimd/xsimd.hpp> <tbb/blocked_range.h>
                   <tbb/parallel_for.h> <tbb/enumerable_thread_specific.h>)
function(pt_layer name)
  file(GLOB srcs CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/src/${name}/*.cpp)
  add_library(pt_${name} STATIC ${srcs} ${ARGN})
  target_include_directories(pt_${name} PUBLIC ${CMAKE_SOURCE_DIR}/src)
  if(name STREQUAL "core")
    target_precompile_headers(pt_core PRIVATE ${PT_PCH_HEADERS})
  else()
    target_precompile_headers(pt_${name} REUSE_FROM pt_core)
  endif()
endfunction()
# The build's id (core/build_info.hpp): the commit CMake was configured at, the compiler and the
# flags that change the machine code. A commit or checkout re-runs the configure step.
find_package(Git QUIET)
set(PT_SOURCE_COMMIT "unknown")
if(GIT_FOUND AND EXISTS ${CMAKE_SOURCE_DIR}/.git)
  execute_process(COMMAND ${GIT_EXECUTABLE} rev-parse --short=12 HEAD WORKING_DIRECTORY ${CMAKE_SOURCE_DIR}
                  OUTPUT_VARIABLE PT_SOURCE_COMMIT OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET RESULT_VARIABLE git_rc)
  if(NOT git_rc EQUAL 0 OR PT_SOURCE_COMMIT STREQUAL "")
    set(PT_SOURCE_COMMIT "unknown")
  endif()
  foreach(f HEAD logs/HEAD)
    if(EXISTS ${CMAKE_SOURCE_DIR}/.git/${f})
      set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/.git/${f})
    endif()
  endforeach()
endif()
set(PT_BUILD_ID "${PT_SOURCE_COMMIT} ${CMAKE_CXX_COMPILER_ID} ${CMAKE_CXX_COMPILER_VERSION} ${CMAKE_BUILD_TYPE}")
if(PT_NATIVE)
  string(APPEND PT_BUILD_ID " native")
endif()
if(PT_SANITIZE)
  string(APPEND PT_BUILD_ID " sanitize")
endif()
configure_file(${CMAKE_SOURCE_DIR}/src/core/build_info.cpp.in ${CMAKE_BINARY_DIR}/generated/build_info.cpp @ONLY)
pt_layer(core ${CMAKE_BINARY_DIR}/generated/build_info.cpp)
target_link_libraries(pt_core PUBLIC pt_deps_core TBB::tbb)
pt_layer(scene)
target_link_libraries(pt_scene PUBLIC pt_core PRIVATE pugixml::pugixml tinyobjloader::tinyobjloader)
pt_layer(accel)
target_link_libraries(pt_accel PUBLIC pt_scene)
pt_layer(render)
target_link_libraries(pt_render PUBLIC pt_accel)
pt_layer(io ${CMAKE_SOURCE_DIR}/third_party/stb_impl.cpp)
if(PT_SANITIZE)
  # stb's JPEG encoder shifts negative DCT coefficients left (stb_image_write.h, its Huffman
  # step): defined in C++20 and what g++ does; UBSan's C++17 check would stop every JPEG output.
  set_source_files_properties(${CMAKE_SOURCE_DIR}/third_party/stb_impl.cpp PROPERTIES COMPILE_OPTIONS -fno-sanitize=shift-base)
endif()
target_link_libraries(pt_io PUBLIC pt_core PRIVATE pt_deps_stb OpenEXR::OpenEXR)
# app: the CLI parser as a library of its own, so that tests can call it; main and trace_rays.
# The live viewer's page is built into the program (no folder is served): index.html becomes a
# string in generated/viewer_page.cpp, and an edit of it re-runs the configure step.
file(READ ${CMAKE_SOURCE_DIR}/src/app/web/index.html PT_VIEWER_PAGE)
configure_file(${CMAKE_SOURCE_DIR}/src/app/web/viewer_page.cpp.in ${CMAKE_BINARY_DIR}/generated/viewer_page.cpp @ONLY)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/src/app/web/index.html)
add_library(pt_app STATIC src/app/cli.cpp src/app/cli_flags.cpp src/app/config_file.cpp src/app/viewer.cpp ${CMAKE_BINARY_DIR}/generated/viewer_page.cpp)
target_link_libraries(pt_app PUBLIC pt_render pt_io PRIVATE CLI11::CLI11 nlohmann_json::nlohmann_json PkgConfig::HTTPLIB)
# Everything, for tests and benchmarks.
add_library(pt_all INTERFACE)
target_link_libraries(pt_all INTERFACE pt_app)

add_executable(pathtracer src/app/main.cpp)
target_link_libraries(pathtracer PRIVATE pt_app nlohmann_json::nlohmann_json)
set_target_properties(pathtracer PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
target_precompile_headers(pathtracer REUSE_FROM pt_core)

# The same program on MPI ranks (OpenMPI): build/pathtracer-mpi. The plain build/pathtracer needs
# no MPI at run time. Left out of sanitizer builds (OpenMPI's own allocations read as leaks there).
find_package(MPI COMPONENTS CXX)
if(MPI_CXX_FOUND AND NOT PT_SANITIZE AND NOT PT_FUZZ)
  add_executable(pathtracer-mpi src/app/main.cpp src/app/mpi_cluster.cpp)
  target_compile_definitions(pathtracer-mpi PRIVATE PT_MPI)
  target_link_libraries(pathtracer-mpi PRIVATE pt_app nlohmann_json::nlohmann_json MPI::MPI_CXX)
  set_target_properties(pathtracer-mpi PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
  target_precompile_headers(pathtracer-mpi REUSE_FROM pt_core)
  set(PT_HAVE_MPI ON)
endif()

add_executable(trace_rays src/app/trace_rays.cpp)
target_link_libraries(trace_rays PRIVATE pt_accel pt_io CLI11::CLI11)
set_target_properties(trace_rays PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
target_precompile_headers(trace_rays REUSE_FROM pt_core)

if(PT_FUZZ)
  add_subdirectory(tests/fuzz)
endif()
if(PT_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(PT_BUILD_PERF)
  add_subdirectory(perf)
endif()
