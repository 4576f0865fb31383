# Benchmarks (not tests). Embree 3 is an optional baseline, never linked into the renderer.
find_package(embree 3 QUIET)

# The RAYS.md generator must evaluate exactly as specified: no FMA contraction, no SLP
# vectorization (g++ 12 drops a float rounding there, see RAYS.md).
add_library(pt_raysets STATIC raysets.cpp)
target_link_libraries(pt_raysets PUBLIC pt_all CLI11::CLI11)
target_compile_options(pt_raysets PRIVATE -fno-tree-vectorize -ffp-contract=off)

add_executable(bench_traverse bench_traverse.cpp)
target_link_libraries(bench_traverse PRIVATE pt_raysets pt_all)
if(embree_FOUND)
  target_compile_definitions(bench_traverse PRIVATE PT_HAVE_EMBREE=1)
  target_link_libraries(bench_traverse PRIVATE embree)
  message(STATUS "bench_traverse: Embree ${embree_VERSION} baseline enabled")
endif()

add_executable(make_rays make_rays.cpp)
target_link_libraries(make_rays PRIVATE pt_raysets pt_all)

add_executable(bench_render bench_render.cpp)
target_link_libraries(bench_render PRIVATE pt_raysets pt_all)
if(embree_FOUND)
  target_compile_definitions(bench_render PRIVATE PT_HAVE_EMBREE=1)
  target_link_libraries(bench_render PRIVATE embree)
endif()

string(TOUPPER "${CMAKE_BUILD_TYPE}" PT_BT)
list(JOIN PT_FP_FLAGS " " PT_FP_FLAGS_STR)
set(PT_FLAGS_STR "${CMAKE_CXX_FLAGS} ${CMAKE_CXX_FLAGS_${PT_BT}} ${PT_FP_FLAGS_STR}")
if(PT_NATIVE)
  string(APPEND PT_FLAGS_STR " -march=native")
endif()
foreach(t bench_traverse bench_render)
  target_compile_definitions(${t} PRIVATE PT_BENCH_FLAGS="${PT_FLAGS_STR}" PT_SHARED_DIR="${CMAKE_SOURCE_DIR}/../shared")
  target_include_directories(${t} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
endforeach()
set_target_properties(bench_traverse make_rays bench_render PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/perf)

add_executable(convergence convergence.cpp)
target_link_libraries(convergence PRIVATE pt_all CLI11::CLI11)
target_compile_definitions(convergence PRIVATE PT_BENCH_FLAGS="${PT_FLAGS_STR}")
target_include_directories(convergence PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
set_target_properties(convergence PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/perf)

# The benchmarks refuse what they cannot mean (CLI11), naming the option.
if(PT_BUILD_TESTS)
  add_test(NAME bench_traverse_refuses_bad_args COMMAND bench_traverse --reps abc)
  set_tests_properties(bench_traverse_refuses_bad_args PROPERTIES PASS_REGULAR_EXPRESSION "--reps: Value abc not in range")
  add_test(NAME bench_render_refuses_bad_args COMMAND bench_render --size 480)
  set_tests_properties(bench_render_refuses_bad_args PROPERTIES PASS_REGULAR_EXPRESSION "--size: At least 2 required")
endif()
