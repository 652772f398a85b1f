// Always-on invariant checks (STYLE C7, after pbrt-v4's check.h). A failed check is a bug in
// softcam, never a user error: it prints the condition and the operands, then aborts.
#pragma once

#include <cstdio>
#include <cstdlib>
#include <sstream>

namespace softcam::detail {
[[noreturn]] inline void CheckFailed(const char* file, int line, const char* what,
                                     const std::string& values = {}) {
    std::fprintf(stderr, "%s:%d: internal error: check failed: %s%s%s\n", file, line, what,
                 values.empty() ? "" : " with ", values.c_str());
    std::abort();
}
template <typename A, typename B>
std::string FormatOperands(const A& a, const B& b) {
    std::ostringstream s;
    s << a << " vs " << b;
    return s.str();
}
}  // namespace softcam::detail

#define SOFTCAM_CHECK(x) \
    ((x) ? (void)0 : ::softcam::detail::CheckFailed(__FILE__, __LINE__, #x))
#define SOFTCAM_CHECK_OP(a, op, b)                                                  \
    (((a)op(b)) ? (void)0                                                           \
                : ::softcam::detail::CheckFailed(__FILE__, __LINE__, #a " " #op " " #b, \
                                                 ::softcam::detail::FormatOperands((a), (b))))
#define SOFTCAM_CHECK_EQ(a, b) SOFTCAM_CHECK_OP(a, ==, b)
#define SOFTCAM_CHECK_LT(a, b) SOFTCAM_CHECK_OP(a, <, b)
#define SOFTCAM_CHECK_LE(a, b) SOFTCAM_CHECK_OP(a, <=, b)
#ifndef NDEBUG
#define SOFTCAM_DCHECK(x) SOFTCAM_CHECK(x)
#else
#define SOFTCAM_DCHECK(x) ((void)0)
#endif
