// What the compiler lets kdcast vectorise by hand, and how a function is compiled for one
// instruction set.
//
// KDCAST_HAVE_SIMD: GCC or Clang, whose vector extensions the packet kernels are written in.
// KDCAST_SIMD_X86: also an x86 target, where copies for AVX2 and AVX-512 are compiled beside the
// baseline and the CPU is asked which of them it runs.
//
// KDCAST_TARGET_BEGIN("isa") ... KDCAST_TARGET_END: the functions between them are compiled for
// that instruction set (GCC: push_options + target; Clang: a target attribute pushed onto every
// function). Whole functions go under the pragma, not __attribute__((target)) on wrappers around
// inline code: packet_kernel.inl says why. Only where KDCAST_SIMD_X86 is set.
#pragma once

#if defined(__GNUC__) || defined(__clang__)
#define KDCAST_HAVE_SIMD 1
#if defined(__x86_64__) || defined(__i386__)
#define KDCAST_SIMD_X86 1
#endif
#endif

#define KDCAST_PRAGMA(text) _Pragma(#text)
#if defined(__clang__)
#define KDCAST_TARGET_BEGIN(isa) \
    KDCAST_PRAGMA(clang attribute push(__attribute__((target(isa))), apply_to = function))
#define KDCAST_TARGET_END KDCAST_PRAGMA(clang attribute pop)
#else
#define KDCAST_TARGET_BEGIN(isa) KDCAST_PRAGMA(GCC push_options) KDCAST_PRAGMA(GCC target(isa))
#define KDCAST_TARGET_END KDCAST_PRAGMA(GCC pop_options)
#endif
