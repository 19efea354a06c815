#pragma once
// The answer of a stability check. A check whose integration failed or ran out of budget has not
// decided anything: it says so (kUndecided) instead of passing the failure off as "unstable".

#include <string_view>

namespace dismantle {

enum class Verdict {
  kStable,     ///< nothing moved beyond the tolerances
  kUnstable,   ///< a body moved: the configuration collapses
  kUndecided,  ///< the simulation could not be carried through (solver failure, budget)
};

/// "stable", "unstable" or "undecided".
constexpr std::string_view VerdictName(Verdict v) {
  switch (v) {
    case Verdict::kStable: return "stable";
    case Verdict::kUnstable: return "unstable";
    case Verdict::kUndecided: return "undecided";
  }
  return "undecided";
}

}  // namespace dismantle
