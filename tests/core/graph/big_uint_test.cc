#include <cstdint>
#include <limits>
#include <string>

#include <gtest/gtest.h>

#include "core/graph/graph_queries.h"

namespace dismantle {
namespace {

constexpr uint64_t kMax64 = std::numeric_limits<uint64_t>::max();

// value * factor by repeated addition (BigUint has no multiplication).
BigUint Times(const BigUint& value, int factor) {
  BigUint out;
  for (int i = 0; i < factor; ++i)
    out += value;
  return out;
}

BigUint Factorial(int n) {
  BigUint out(1);
  for (int k = 2; k <= n; ++k)
    out = Times(out, k);
  return out;
}

// A default BigUint is zero in every representation.
TEST(BigUintTest, ZeroByDefault) {
  const BigUint dut;
  EXPECT_TRUE(dut.IsZero());
  EXPECT_EQ(dut.ToString(), "0");
  EXPECT_EQ(dut.ToUint64(), uint64_t{0});
  EXPECT_EQ(dut, BigUint(0));
}

// 64-bit values round-trip through the decimal string and ToUint64.
TEST(BigUintTest, SixtyFourBitValues) {
  const BigUint dut(kMax64);
  EXPECT_EQ(dut.ToString(), "18446744073709551615");
  EXPECT_EQ(dut.ToUint64(), kMax64);
  EXPECT_EQ(BigUint(1000000000).ToString(), "1000000000");
  EXPECT_EQ(BigUint(999999999).ToString(), "999999999");
}

// Addition carries from one 32-bit limb to the next and past 64 bits.
TEST(BigUintTest, AdditionCarriesAcrossLimbs) {
  BigUint dut(0xFFFFFFFFull);
  dut += BigUint(1);
  EXPECT_EQ(dut, BigUint(uint64_t{1} << 32));

  const BigUint past = BigUint(kMax64) + BigUint(1);
  EXPECT_EQ(past.ToString(), "18446744073709551616");
  EXPECT_FALSE(past.ToUint64().has_value());

  // A carry that ripples through several full limbs.
  const BigUint big = *BigUint::FromString("340282366920938463463374607431768211455");  // 2^128-1
  EXPECT_EQ((big + BigUint(1)).ToString(), "340282366920938463463374607431768211456");
  EXPECT_EQ((BigUint(1) + big).ToString(), "340282366920938463463374607431768211456");
}

// Subtraction borrows across limbs and trims to a canonical zero.
TEST(BigUintTest, SubtractionBorrowsAcrossLimbs) {
  const BigUint two64 = BigUint(kMax64) + BigUint(1);
  EXPECT_EQ(two64 - BigUint(1), BigUint(kMax64));
  EXPECT_EQ(BigUint(uint64_t{1} << 32) - BigUint(1), BigUint(0xFFFFFFFFull));
  const BigUint dut = two64 - two64;
  EXPECT_TRUE(dut.IsZero());
  EXPECT_EQ(dut, BigUint());
  EXPECT_EQ(BigUint(12345) - BigUint(0), BigUint(12345));
}

// Subtracting a larger value is a contract violation that aborts.
TEST(BigUintDeathTest, NegativeDifferenceAborts) {
  EXPECT_DEATH(BigUint(1) - BigUint(2), "negative");
}

// Comparison orders by length first, then from the most significant limb.
TEST(BigUintTest, Comparison) {
  const BigUint two64 = BigUint(kMax64) + BigUint(1);
  EXPECT_TRUE(BigUint(kMax64) < two64);
  EXPECT_FALSE(two64 < BigUint(kMax64));
  EXPECT_TRUE(BigUint(3) < BigUint(4));
  EXPECT_FALSE(BigUint(4) < BigUint(4));
  EXPECT_TRUE(BigUint() < BigUint(1));
  EXPECT_TRUE(BigUint(uint64_t{1} << 32) < BigUint((uint64_t{1} << 32) + 1));
}

// Decimal strings parse, leading zeros included, and round-trip.
TEST(BigUintTest, FromStringParses) {
  EXPECT_EQ(*BigUint::FromString("0"), BigUint());
  EXPECT_EQ(*BigUint::FromString("000123"), BigUint(123));
  EXPECT_EQ(*BigUint::FromString("18446744073709551615"), BigUint(kMax64));
  const std::string digits = "123456789012345678901234567890123456789012345678901234567890";
  auto dut = BigUint::FromString(digits);
  ASSERT_TRUE(dut.has_value());
  EXPECT_EQ(dut->ToString(), digits);
  // Exactly nine and eighteen digits, the chunk boundaries.
  EXPECT_EQ(BigUint::FromString("999999999")->ToString(), "999999999");
  EXPECT_EQ(BigUint::FromString("100000000000000000")->ToString(), "100000000000000000");
}

// Anything but plain decimal digits is an invalid argument.
TEST(BigUintTest, FromStringRejectsNonDecimal) {
  for (const std::string bad : {"", "-1", "+1", " 1", "1 ", "12a", "1.5", "1e5", "0x10"}) {
    auto dut = BigUint::FromString(bad);
    ASSERT_FALSE(dut.has_value()) << "\"" << bad << "\"";
    EXPECT_EQ(dut.error().code, ErrorCode::kInvalidArgument);
  }
  auto too_long = BigUint::FromString(std::string(1001, '1'));
  ASSERT_FALSE(too_long.has_value());
  EXPECT_EQ(too_long.error().code, ErrorCode::kInvalidArgument);
  EXPECT_TRUE(BigUint::FromString(std::string(1000, '9')).has_value());
}

// Factorials past 2^64 come out exactly (25! has 26 digits).
TEST(BigUintTest, LargeFactorials) {
  EXPECT_EQ(Factorial(20).ToUint64(), uint64_t{2432902008176640000});
  EXPECT_EQ(Factorial(21).ToString(), "51090942171709440000");
  const BigUint dut = Factorial(25);
  EXPECT_EQ(dut.ToString(), "15511210043330985984000000");
  EXPECT_EQ(*BigUint::FromString("15511210043330985984000000"), dut);
  EXPECT_EQ(Times(Factorial(24), 25) - Factorial(24), Times(Factorial(24), 24));
}

}  // namespace
}  // namespace dismantle
