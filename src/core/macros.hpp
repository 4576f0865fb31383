#pragma once
// The project's two macros.
#include <cassert>

// PT_FORCEINLINE: for the small functions of the hot loops (box and pack tests, the sampler's
// draws, light weights) that must inline into their callers whatever the compiler's heuristics.
// The sanitizer and fuzzing builds define PT_NO_FORCEINLINE: instrumented, the forced inlining
// of the traversal kernels into every caller took g++ 222 s on trace_rays.cpp alone (31 s without).
#ifdef PT_NO_FORCEINLINE
#define PT_FORCEINLINE inline
#else
#define PT_FORCEINLINE inline __attribute__((always_inline))
#endif

// PT_DEBUG_ASSERT: invariants of the hot loops (stack bounds), checked in Debug and sanitizer
// builds (PT_DEBUG_CHECKS) and compiled out of Release, whose flags do not define NDEBUG.
#ifdef PT_DEBUG_CHECKS
#define PT_DEBUG_ASSERT(cond) assert(cond)
#else
#define PT_DEBUG_ASSERT(cond) ((void)0)
#endif
