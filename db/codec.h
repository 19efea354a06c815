#pragma once
// Compact binary encodings of the store's columns and the opaque page tokens. Internal to db/.

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "core/common/error.h"
#include "core/common/verdict.h"
#include "core/graph/disassembly_graph.h"

namespace dismantle::db {

/// Bytes per stored graph node: 8 bytes little-endian mask, 1 byte Decision.
inline constexpr size_t kGraphNodeBytes = 9;

/// Packs `nodes` as kGraphNodeBytes each, in order.
std::string EncodeGraphNodes(const std::vector<GraphNode>& nodes);
/// Unpacks EncodeGraphNodes. Errors: kInternal if the size is not a multiple of 9 or a decision
/// byte is unknown (a corrupt row).
Result<std::vector<GraphNode>> DecodeGraphNodes(std::string_view bytes);

/// Packs body ids as 4-byte little-endian two's-complement integers.
std::string EncodeOrder(const std::vector<int>& order);
/// Unpacks EncodeOrder. Errors: kInternal if the size is not a multiple of 4.
Result<std::vector<int>> DecodeOrder(std::string_view bytes);

/// A verdict as stored: 0 stable, 1 unstable, 2 undecided.
int EncodeVerdict(Verdict verdict);
/// Parses EncodeVerdict. Errors: kInternal for another number (a corrupt row).
Result<Verdict> DecodeVerdict(int64_t stored);

/// A listing's page size: <= 0 is 50, at most 1000.
inline int ClampPageSize(int page_size) {
  return page_size <= 0 ? 50 : (page_size > 1000 ? 1000 : page_size);
}

/// A keyset position: the last item of a page, in (created_at_ms, id) order.
struct PageKey {
  int64_t created_at_ms = 0;
  std::string id;
};

/// An opaque token for `key` in the listing named `listing` (one lower-case letter, so a token
/// from one listing is refused by another).
std::string EncodePageToken(char listing, const PageKey& key);
/// Parses EncodePageToken. Errors: kInvalidArgument for anything it did not make.
Result<PageKey> DecodePageToken(char listing, std::string_view token);

}  // namespace dismantle::db
