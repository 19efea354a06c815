#pragma once
// Invalid scenes with the JSON pointer each must be rejected at (reliability.md T6), shared by
// the parser's table test and the server's end-to-end test. Mesh references name "cube" (a
// closed 0.1 m cube) and "open" (the same, one triangle missing); a test resolves or uploads
// them.

#include <string>
#include <vector>

namespace dismantle::testing {

struct BadScene {
  const char* what;
  std::string json;
  std::string pointer;  ///< of the first violation ("" for the document itself)
};

/// Every case.
std::vector<BadScene> BadSceneTable();
/// Valid scenes built from the same blocks, so each case fails for its own reason.
std::vector<std::string> BadSceneBaselines();

}  // namespace dismantle::testing
