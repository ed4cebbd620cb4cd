#pragma once
// Replacement global operator new/delete that count the bytes each thread allocates, so a
// test can show a hostile message is refused before anything is allocated. Include in
// exactly one translation unit of a program.
#include <cstdint>
#include <cstdlib>
#include <new>

#include "support/hostile_messages.h"

namespace hrc::testing {
namespace {
thread_local int64_t g_bytes_allocated = 0;
}
int64_t bytes_allocated_on_this_thread() { return g_bytes_allocated; }
}  // namespace hrc::testing

// Not inlined: GCC would otherwise see a malloc() pointer reach operator delete.
__attribute__((noinline)) void* operator new(std::size_t n) {
  hrc::testing::g_bytes_allocated += static_cast<int64_t>(n);
  if (void* p = std::malloc(n == 0 ? 1 : n)) return p;
  throw std::bad_alloc();
}
__attribute__((noinline)) void* operator new[](std::size_t n) { return ::operator new(n); }
__attribute__((noinline)) void operator delete(void* p) noexcept { std::free(p); }
__attribute__((noinline)) void operator delete[](void* p) noexcept { std::free(p); }
__attribute__((noinline)) void operator delete(void* p, std::size_t) noexcept { std::free(p); }
__attribute__((noinline)) void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
