// A binary built for x86-64-v3 (CMake's STRIDE_ARCH) checks, before any other code of the
// executable runs, that the CPU has AVX2 and FMA, and otherwise stops with a message instead of
// dying of SIGILL somewhere later. This file is compiled for plain x86-64 (CMakeLists.txt).
#include <cstdio>
#include <cstdlib>

namespace {

// Priority 101: before every constructor of default priority in the executable's own objects.
__attribute__((constructor(101))) void check_instruction_set() {
#if STRIDE_ARCH_V3
  __builtin_cpu_init();
  if (!__builtin_cpu_supports("avx2") || !__builtin_cpu_supports("fma")) {
    std::fputs("stride: this binary was built for x86-64-v3 (AVX2 and FMA) and this CPU lacks "
               "them; rebuild with cmake -DSTRIDE_ARCH=x86-64 (CMakeLists.txt)\n",
               stderr);
    std::_Exit(2);
  }
#endif
}

}  // namespace
