# libFuzzer targets (clang only): `make fuzz` builds them in build-fuzz and runs each for a while.
foreach(t fuzz_dae fuzz_obj fuzz_camera)
  add_executable(${t} ${t}.cpp)
  target_link_libraries(${t} PRIVATE pt_all)
  target_link_options(${t} PRIVATE -fsanitize=fuzzer)
endforeach()
