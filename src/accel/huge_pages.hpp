#pragma once
// Large build and tree arrays on 2 MiB pages where the system grants them on request (Linux's
// transparent huge pages in madvise mode): one page fault per 2 MiB instead of per 4 KiB, where
// page faults are dear (perf/README.md).
#include <cstddef>
#include <cstdlib>
#include <new>

#if defined(__linux__)
#include <sys/mman.h>
#endif
#if defined(__GLIBC__)
#include <malloc.h>
#endif

namespace pt {

/// Blocks from this size up are 2 MiB-aligned and advised as huge pages.
inline constexpr size_t kHugePageBytes = size_t(1) << 21;

/// bytes of memory aligned to align (at most kHugePageBytes), uninitialized; give it back with
/// free_pages(p, bytes, align), the same bytes and align.
inline void* alloc_pages(size_t bytes, size_t align = alignof(std::max_align_t)) {
  if (bytes < kHugePageBytes) return ::operator new(bytes, std::align_val_t(align));
  const size_t rounded = (bytes + kHugePageBytes - 1) & ~(kHugePageBytes - 1);
  void* p = std::aligned_alloc(kHugePageBytes, rounded);
  if (!p) throw std::bad_alloc();
#if defined(__linux__) && defined(MADV_HUGEPAGE)
  madvise(p, rounded, MADV_HUGEPAGE);  // advice only: without huge pages the block still works
#endif
  return p;
}

inline void free_pages(void* p, size_t bytes, size_t align = alignof(std::max_align_t)) noexcept {
  if (bytes < kHugePageBytes)
    ::operator delete(p, std::align_val_t(align));
  else
    std::free(p);
}

/// A process policy for the programs' main(): freed blocks stay in the process for the next
/// allocation. A build allocates and frees arrays of 128 KiB to a few MiB (a node's children's
/// references); glibc maps each one afresh and unmaps it when freed until its adaptive mmap
/// threshold has grown past them, so a process's first builds fault the same pages in again and
/// again (what that costs: perf/README.md). Blocks under 32 MiB (glibc's largest threshold) then come from the heap,
/// which is trimmed only past 256 MiB free.
inline void keep_freed_memory() {
#if defined(__GLIBC__)
  mallopt(M_MMAP_THRESHOLD, 32 << 20);
  mallopt(M_TRIM_THRESHOLD, 256 << 20);
#endif
}

/// A std::vector allocator on alloc_pages, elements left uninitialized by resize (their own
/// default constructors only).
template <class T>
struct PageAllocator {
  using value_type = T;
  PageAllocator() = default;
  template <class U>
  PageAllocator(const PageAllocator<U>&) noexcept {}
  T* allocate(size_t n) {
    if (n > size_t(-1) / sizeof(T)) throw std::bad_array_new_length();
    return static_cast<T*>(alloc_pages(n * sizeof(T), alignof(T) > alignof(std::max_align_t) ? alignof(T) : alignof(std::max_align_t)));
  }
  void deallocate(T* p, size_t n) noexcept {
    free_pages(p, n * sizeof(T), alignof(T) > alignof(std::max_align_t) ? alignof(T) : alignof(std::max_align_t));
  }
  template <class U>
  void construct(U* p) noexcept(noexcept(U())) {
    ::new (static_cast<void*>(p)) U;
  }
  template <class U, class... A>
  void construct(U* p, A&&... a) {
    ::new (static_cast<void*>(p)) U(static_cast<A&&>(a)...);
  }
  template <class U>
  bool operator==(const PageAllocator<U>&) const noexcept {
    return true;
  }
};

}  // namespace pt
