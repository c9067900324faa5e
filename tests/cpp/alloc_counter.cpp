// Heap-allocation counter shared by the allocation test (tests/cpp/test_allocations.cpp) and the
// benchmark binary: replaces malloc, calloc, realloc, free, the aligned allocators and every
// operator new / delete (forwarding to glibc's __libc_* functions), and counts the calls made
// while counting is switched on. Shared libraries (Pinocchio) resolve malloc to these definitions
// too, so their allocations are seen. Link it into an executable of its own.
#include "alloc_counter.hpp"

#include <atomic>
#include <cerrno>
#include <cstddef>
#include <new>

extern "C" {
void* __libc_malloc(std::size_t size);
void* __libc_calloc(std::size_t n, std::size_t size);
void* __libc_realloc(void* p, std::size_t size);
void __libc_free(void* p);
void* __libc_memalign(std::size_t alignment, std::size_t size);
}

namespace {
std::atomic<bool> g_counting{false};
std::atomic<long> g_allocations{0};
std::atomic<long> g_frees{0};

inline void noteAllocation() {
  if (g_counting.load(std::memory_order_relaxed))
    g_allocations.fetch_add(1, std::memory_order_relaxed);
}

inline void noteFree(void* p) {
  if (p && g_counting.load(std::memory_order_relaxed))
    g_frees.fetch_add(1, std::memory_order_relaxed);
}

void* allocateOrThrow(std::size_t size) {
  noteAllocation();
  void* p = __libc_malloc(size ? size : 1);
  if (!p) throw std::bad_alloc();
  return p;
}
void* allocateAlignedOrThrow(std::size_t size, std::align_val_t alignment) {
  noteAllocation();
  void* p = __libc_memalign(static_cast<std::size_t>(alignment), size ? size : 1);
  if (!p) throw std::bad_alloc();
  return p;
}
}  // namespace

namespace alloc_counter {
void start() {
  g_allocations.store(0);
  g_frees.store(0);
  g_counting.store(true);
}
long allocations() { return g_allocations.load(std::memory_order_relaxed); }
long frees() { return g_frees.load(std::memory_order_relaxed); }
long stop() {
  g_counting.store(false);
  return g_allocations.load();
}
}  // namespace alloc_counter

extern "C" {
void* malloc(std::size_t size) noexcept {
  noteAllocation();
  return __libc_malloc(size);
}
void* calloc(std::size_t n, std::size_t size) noexcept {
  noteAllocation();
  return __libc_calloc(n, size);
}
void* realloc(void* p, std::size_t size) noexcept {
  noteAllocation();
  return __libc_realloc(p, size);
}
void free(void* p) noexcept {
  noteFree(p);
  __libc_free(p);
}
void* aligned_alloc(std::size_t alignment, std::size_t size) noexcept {
  noteAllocation();
  return __libc_memalign(alignment, size);
}
void* memalign(std::size_t alignment, std::size_t size) noexcept {
  noteAllocation();
  return __libc_memalign(alignment, size);
}
int posix_memalign(void** out, std::size_t alignment, std::size_t size) noexcept {
  noteAllocation();
  void* p = __libc_memalign(alignment, size);
  if (!p) return ENOMEM;
  *out = p;
  return 0;
}
}  // extern "C"

void* operator new(std::size_t size) { return allocateOrThrow(size); }
void* operator new[](std::size_t size) { return allocateOrThrow(size); }
void* operator new(std::size_t size, const std::nothrow_t&) noexcept {
  noteAllocation();
  return __libc_malloc(size ? size : 1);
}
void* operator new[](std::size_t size, const std::nothrow_t&) noexcept {
  noteAllocation();
  return __libc_malloc(size ? size : 1);
}
void* operator new(std::size_t size, std::align_val_t al) { return allocateAlignedOrThrow(size, al); }
void* operator new[](std::size_t size, std::align_val_t al) {
  return allocateAlignedOrThrow(size, al);
}
void operator delete(void* p) noexcept {
  noteFree(p);
  __libc_free(p);
}
void operator delete[](void* p) noexcept {
  noteFree(p);
  __libc_free(p);
}
void operator delete(void* p, std::size_t) noexcept {
  noteFree(p);
  __libc_free(p);
}
void operator delete[](void* p, std::size_t) noexcept {
  noteFree(p);
  __libc_free(p);
}
void operator delete(void* p, std::align_val_t) noexcept {
  noteFree(p);
  __libc_free(p);
}
void operator delete[](void* p, std::align_val_t) noexcept {
  noteFree(p);
  __libc_free(p);
}
void operator delete(void* p, std::size_t, std::align_val_t) noexcept {
  noteFree(p);
  __libc_free(p);
}
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept {
  noteFree(p);
  __libc_free(p);
}
