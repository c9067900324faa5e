#pragma once
/// Heap-allocation counter (alloc_counter.cpp replaces malloc, free and operator new/delete).
/// Link alloc_counter.cpp into an executable of its own; used by the allocation test and the
/// benchmark binary.
namespace alloc_counter {
/// Resets both counts and starts counting.
void start();
/// Allocations (malloc, calloc, realloc, aligned, new) since start().
long allocations();
/// Frees (free, delete) since start().
long frees();
/// Stops counting; returns allocations().
long stop();
}  // namespace alloc_counter
