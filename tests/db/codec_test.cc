#include "db/codec.h"

#include <cctype>
#include <string>
#include <vector>

#include <gtest/gtest.h>

namespace dismantle::db {
namespace {

// Graph nodes pack to 9 bytes each, little-endian, and unpack to the same nodes.
TEST(GraphNodesCodec, RoundTripAndLayout) {
  const std::vector<GraphNode> nodes = {{0x0102030405060708ull, Decision::kPriorA},
                                        {~uint64_t{0}, Decision::kClustersC},
                                        {0, Decision::kSimulated}};
  const std::string bytes = EncodeGraphNodes(nodes);
  ASSERT_EQ(bytes.size(), 27u);
  EXPECT_EQ(static_cast<unsigned char>(bytes[0]), 0x08);
  EXPECT_EQ(static_cast<unsigned char>(bytes[7]), 0x01);
  EXPECT_EQ(static_cast<unsigned char>(bytes[8]), 1);
  Result<std::vector<GraphNode>> dut = DecodeGraphNodes(bytes);
  ASSERT_TRUE(dut) << dut.error().message;
  ASSERT_EQ(dut->size(), 3u);
  for (size_t i = 0; i < nodes.size(); ++i) {
    EXPECT_EQ((*dut)[i].mask, nodes[i].mask);
    EXPECT_EQ((*dut)[i].decided_by, nodes[i].decided_by);
  }
}

// A truncated blob or an unknown decision byte is reported, not decoded.
TEST(GraphNodesCodec, CorruptBlobs) {
  std::string bytes = EncodeGraphNodes({{5, Decision::kSimulated}});
  EXPECT_EQ(DecodeGraphNodes(bytes.substr(0, 8)).error().code, ErrorCode::kInternal);
  bytes[8] = 9;
  EXPECT_EQ(DecodeGraphNodes(bytes).error().code, ErrorCode::kInternal);
  EXPECT_TRUE(DecodeGraphNodes("")->empty());
}

// Demonstration orders keep their values, negative ones included.
TEST(OrderCodec, RoundTrip) {
  const std::vector<int> order = {3, 0, 63, -1, 1 << 30};
  EXPECT_EQ(*DecodeOrder(EncodeOrder(order)), order);
  EXPECT_FALSE(DecodeOrder("abc"));
}

// A token round-trips and is refused by another listing.
TEST(PageToken, RoundTrip) {
  const std::string token = EncodePageToken('s', PageKey{1700000000123, "ab.cd-ef"});
  Result<PageKey> dut = DecodePageToken('s', token);
  ASSERT_TRUE(dut) << dut.error().message;
  EXPECT_EQ(dut->created_at_ms, 1700000000123);
  EXPECT_EQ(dut->id, "ab.cd-ef");
  EXPECT_EQ(DecodePageToken('j', token).error().code, ErrorCode::kInvalidArgument);
}

// Everything the encoder did not make is kInvalidArgument.
TEST(PageToken, Malformed) {
  const std::string good = EncodePageToken('s', PageKey{42, "id"});
  for (const std::string& bad :
       {std::string("zz"), std::string("abc"), good.substr(0, 8), good + "0", std::string(600, '0'),
        EncodePageToken('s', PageKey{-1, "id"}), EncodePageToken('s', PageKey{42, ""}),
        EncodePageToken('s', PageKey{42, "a b"}),
        std::string("732e34322e6964").replace(0, 2, "ZZ")}) {
    Result<PageKey> dut = DecodePageToken('s', bad);
    EXPECT_FALSE(dut) << bad;
    if (!dut) {
      EXPECT_EQ(dut.error().code, ErrorCode::kInvalidArgument);
    }
  }
  // Upper-case hex is not what the encoder makes.
  std::string upper = good;
  for (char& c : upper)
    c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  EXPECT_FALSE(DecodePageToken('s', upper));
  EXPECT_TRUE(DecodePageToken('s', "732e34322e6964"));  // "s.42.id"
}

}  // namespace
}  // namespace dismantle::db
