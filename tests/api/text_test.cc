// Client bytes that may go into the store as text (api/text.h).

#include "api/text.h"

#include <string>

#include <gtest/gtest.h>

namespace dismantle::api {
namespace {

TEST(StorableTextTest, AcceptsUtf8OfEveryLength) {
  EXPECT_TRUE(IsStorableText(""));
  EXPECT_TRUE(IsStorableText("d56d55625ead7dbec203ec7cc1165cee"));
  EXPECT_TRUE(IsStorableText("caf\xc3\xa9"));       // U+00E9
  EXPECT_TRUE(IsStorableText("\xe2\x82\xac"));      // U+20AC
  EXPECT_TRUE(IsStorableText("\xed\x9f\xbf"));      // U+D7FF, below the surrogates
  EXPECT_TRUE(IsStorableText("\xf0\x9f\x98\x80"));  // U+1F600
  EXPECT_TRUE(IsStorableText("\xf4\x8f\xbf\xbf"));  // U+10FFFF, the last
}

TEST(StorableTextTest, RefusesWhatPostgresRefuses) {
  EXPECT_FALSE(IsStorableText(std::string("a\0b", 3)));  // NUL
  EXPECT_FALSE(IsStorableText("\xff"));
  EXPECT_FALSE(IsStorableText("\x80"));      // a continuation byte first
  EXPECT_FALSE(IsStorableText("\xc3\x28"));  // a lead without its continuation
  EXPECT_FALSE(IsStorableText("\xc3"));      // cut short
  EXPECT_FALSE(IsStorableText("\xe2\x82"));
  EXPECT_FALSE(IsStorableText("\xc0\xaf"));  // overlong '/'
  EXPECT_FALSE(IsStorableText("\xe0\x80\xaf"));
  EXPECT_FALSE(IsStorableText("\xf0\x80\x80\xaf"));
  EXPECT_FALSE(IsStorableText("\xed\xa0\x80"));      // U+D800, a surrogate
  EXPECT_FALSE(IsStorableText("\xf4\x90\x80\x80"));  // past U+10FFFF
  EXPECT_FALSE(IsStorableText("\xf5\x80\x80\x80"));
}

TEST(StorableTextTest, PrintableAsciiIsAnRfc8941String) {
  EXPECT_TRUE(IsPrintableAscii("k1 ~!"));
  EXPECT_FALSE(IsPrintableAscii("k\xff"));
  EXPECT_FALSE(IsPrintableAscii("k\t1"));
  EXPECT_FALSE(IsPrintableAscii("caf\xc3\xa9"));
}

}  // namespace
}  // namespace dismantle::api
