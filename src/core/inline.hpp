#pragma once
// PT_FORCEINLINE: for the small functions of the hot loops (box and pack tests, the sampler's
// draws, light weights) that must inline into their callers whatever the compiler's heuristics.
#define PT_FORCEINLINE inline __attribute__((always_inline))
