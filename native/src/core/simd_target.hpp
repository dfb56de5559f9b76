// KDCAST_TARGET_BEGIN("isa") ... KDCAST_TARGET_END: the functions between them are compiled for
// that instruction set (GCC: push_options + target; Clang: a target attribute pushed onto every
// function). Whole functions go under the pragma, not __attribute__((target)) on wrappers around
// inline code: packet_kernels.cpp says why. Only for GCC and Clang on x86; callers check.
#pragma once

#define KDCAST_PRAGMA(text) _Pragma(#text)
#if defined(__clang__)
#define KDCAST_TARGET_BEGIN(isa) \
    KDCAST_PRAGMA(clang attribute push(__attribute__((target(isa))), apply_to = function))
#define KDCAST_TARGET_END KDCAST_PRAGMA(clang attribute pop)
#else
#define KDCAST_TARGET_BEGIN(isa) KDCAST_PRAGMA(GCC push_options) KDCAST_PRAGMA(GCC target(isa))
#define KDCAST_TARGET_END KDCAST_PRAGMA(GCC pop_options)
#endif
