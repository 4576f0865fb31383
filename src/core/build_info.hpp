#pragma once
// Which build this is: the source commit, the compiler and the flags that change the machine code.
// Checkpoints record it and MPI ranks compare it, since another build may round differently.

namespace pt {

/// "<commit> <compiler> <version> <build type> <ISA flags>"; the commit is the one CMake was
/// configured at ("unknown" outside a git checkout).
const char* build_id();

}  // namespace pt
