#pragma once
// The project's two macros.
#include <cassert>

// PT_FORCEINLINE: for the small functions of the hot loops (box and pack tests, the sampler's
// draws, light weights) that must inline into their callers whatever the compiler's heuristics.
#define PT_FORCEINLINE inline __attribute__((always_inline))

// PT_DEBUG_ASSERT: invariants of the hot loops (stack bounds), checked in Debug and sanitizer
// builds (PT_DEBUG_CHECKS) and compiled out of Release, whose flags do not define NDEBUG.
#ifdef PT_DEBUG_CHECKS
#define PT_DEBUG_ASSERT(cond) assert(cond)
#else
#define PT_DEBUG_ASSERT(cond) ((void)0)
#endif
