#pragma once
// Whether this test binary (and so the `dismantle` it starts, built alongside) runs under a
// sanitizer (scripts/sanitize.sh), and how much looser its time and memory bounds must be
// there: ASan's redzones and quarantine and TSan's shadow memory multiply memory, and both slow
// the code several times. The bounds themselves hold in the normal build; under a sanitizer a
// test still catches the regressions they guard (which were 10x to 1000x).

namespace dismantle::testing {

#if defined(__SANITIZE_THREAD__)
inline constexpr double kSanitizerFactor = 8.0;
#elif defined(__SANITIZE_ADDRESS__)
inline constexpr double kSanitizerFactor = 3.0;
#else
inline constexpr double kSanitizerFactor = 1.0;
#endif

}  // namespace dismantle::testing
