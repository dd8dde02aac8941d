// A dozen lines of unit-test harness (no third-party framework to install): TEST()
// registers a case, CHECK() records a failure and carries on. The runner takes an
// optional name prefix and ends with "N passed, N failed", which pytest and CI read.
#pragma once

#include <cmath>
#include <cstdio>

namespace t {
struct Case {
    const char* name;
    void (*fn)();
    Case* next;
};
Case*& registry();
int& failures();
struct Register {
    Register(Case* c) { c->next = registry(); registry() = c; }
};
}  // namespace t

#define TEST(name)                                                  \
    static void test_##name();                                      \
    static t::Case case_##name = {#name, &test_##name, nullptr};    \
    static t::Register reg_##name(&case_##name);                    \
    static void test_##name()

#define CHECK(cond)                                                                   \
    do {                                                                              \
        if (!(cond)) {                                                                \
            std::printf("  CHECK failed %s:%d: %s\n", __FILE__, __LINE__, #cond);     \
            ++t::failures();                                                          \
        }                                                                             \
    } while (0)

#define CHECK_NEAR(a, b, tol)                                                         \
    do {                                                                              \
        const double a_ = (a), b_ = (b);                                              \
        if (!(std::fabs(a_ - b_) <= (tol))) {                                         \
            std::printf("  CHECK_NEAR failed %s:%d: %s = %.9g, %s = %.9g\n", __FILE__, \
                        __LINE__, #a, a_, #b, b_);                                    \
            ++t::failures();                                                          \
        }                                                                             \
    } while (0)
