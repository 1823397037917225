// RFC 8785 (JCS) canonical JSON and the strict reader.
//
// Vectors: RFC 8785 Appendix B (number serialisation: IEEE 754 bit patterns and the expected
// text), section 3.2.2 (the combined example, whose UTF-8 output section 3.2.4 lists) and
// section 3.2.3 (member sorting by UTF-16 code units), transcribed into this file from the RFC.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>

#include "certificates/canonical_json.h"
#include "common/error.h"

namespace safed::certificates {
namespace {

using nlohmann::json;

double FromBits(std::uint64_t bits) {
  double d;
  std::memcpy(&d, &bits, sizeof(d));
  return d;
}

TEST(CanonicalJson, Rfc8785AppendixBNumbers) {
  const struct {
    std::uint64_t bits;
    const char* text;
  } kVectors[] = {
      {0x0000000000000000, "0"},
      {0x8000000000000000, "0"},  // minus zero
      {0x0000000000000001, "5e-324"},
      {0x8000000000000001, "-5e-324"},
      {0x7fefffffffffffff, "1.7976931348623157e+308"},
      {0xffefffffffffffff, "-1.7976931348623157e+308"},
      {0x4340000000000000, "9007199254740992"},
      {0xc340000000000000, "-9007199254740992"},
      {0x4430000000000000, "295147905179352830000"},
      {0x44b52d02c7e14af5, "9.999999999999997e+22"},
      {0x44b52d02c7e14af6, "1e+23"},
      {0x44b52d02c7e14af7, "1.0000000000000001e+23"},
      {0x444b1ae4d6e2ef4e, "999999999999999700000"},
      {0x444b1ae4d6e2ef4f, "999999999999999900000"},
      {0x444b1ae4d6e2ef50, "1e+21"},
      {0x3eb0c6f7a0b5ed8c, "9.999999999999997e-7"},
      {0x3eb0c6f7a0b5ed8d, "0.000001"},
      {0x41b3de4355555553, "333333333.3333332"},
      {0x41b3de4355555554, "333333333.33333325"},
      {0x41b3de4355555555, "333333333.3333333"},
      {0x41b3de4355555556, "333333333.3333334"},
      {0x41b3de4355555557, "333333333.33333343"},
      {0xbecbf647612f3696, "-0.0000033333333333333333"},
      {0x43143ff3c1cb0959, "1424953923781206.2"},  // round to even
  };
  for (const auto& v : kVectors) {
    EXPECT_EQ(FormatEs6Number(FromBits(v.bits)), v.text) << std::hex << v.bits;
    EXPECT_EQ(Canonicalize(json(FromBits(v.bits))), v.text) << std::hex << v.bits;
  }
  // Appendix B's NaN and Infinity rows have no serialisation: they must be refused.
  EXPECT_THROW(FormatEs6Number(FromBits(0x7fffffffffffffff)), InputError);
  EXPECT_THROW(FormatEs6Number(FromBits(0x7ff0000000000000)), InputError);
  EXPECT_THROW(Canonicalize(json(-std::numeric_limits<double>::infinity())), InputError);
  EXPECT_THROW(Canonicalize(json{{"a", std::nan("")}}), InputError);
}

TEST(CanonicalJson, Es6LayoutThresholds) {
  // ECMA-262 7.1.12.1: plain notation for 1e-6 <= |x| < 1e21, exponent notation outside.
  EXPECT_EQ(FormatEs6Number(1e21), "1e+21");
  EXPECT_EQ(FormatEs6Number(1e20), "100000000000000000000");
  EXPECT_EQ(FormatEs6Number(1e-6), "0.000001");
  EXPECT_EQ(FormatEs6Number(1e-7), "1e-7");
  EXPECT_EQ(FormatEs6Number(1.5e-7), "1.5e-7");
  EXPECT_EQ(FormatEs6Number(123.456), "123.456");
  EXPECT_EQ(FormatEs6Number(-0.5), "-0.5");
  EXPECT_EQ(FormatEs6Number(1e300), "1e+300");
  EXPECT_EQ(FormatEs6Number(4.5), "4.5");
  EXPECT_EQ(FormatEs6Number(0.002), "0.002");
  EXPECT_EQ(Canonicalize(json(3)), "3");
  EXPECT_EQ(Canonicalize(json(-17)), "-17");
  // 2^60 is a double; ES6 prints its shortest round-trip digits padded with zeros.
  EXPECT_EQ(Canonicalize(json(std::uint64_t{1} << 60)), "1152921504606847000");
  EXPECT_THROW(Canonicalize(json((std::uint64_t{1} << 60) + 1)), InputError);
}

TEST(CanonicalJson, Rfc8785Section322Example) {
  // The input of section 3.2.2 (whitespace and escapes as in the RFC).
  const std::string input = R"({
    "numbers": [333333333.33333329, 1E30, 4.50, 2e-3, 0.000000000000000000000000001],
    "string": "\u20ac$\u000F\u000aA'\u0042\u0022\u005c\\\"\/",
    "literals": [null, true, false]
  })";
  const std::string expected =
      "{\"literals\":[null,true,false],\"numbers\":[333333333.3333333,1e+30,4.5,0.002,1e-27],"
      "\"string\":\"\xE2\x82\xAC$\\u000f\\nA'B\\\"\\\\\\\\\\\"/\"}";
  EXPECT_EQ(Canonicalize(ParseStrictJsonOrThrow(input, "test")), expected);
  // Section 3.2.4 lists the same output as UTF-8 bytes; check its first and last bytes.
  const std::string out = Canonicalize(ParseStrictJsonOrThrow(input, "test"));
  ASSERT_GE(out.size(), 4u);
  EXPECT_EQ(out.substr(0, 4), "{\"li");
  EXPECT_EQ(out.substr(out.size() - 3), "/\"}");
}

TEST(CanonicalJson, Rfc8785Section323SortsByUtf16CodeUnits) {
  const std::string input = R"({
    "\u20ac": "Euro Sign",
    "\r": "Carriage Return",
    "\ufb33": "Hebrew Letter Dalet With Dagesh",
    "1": "One",
    "\ud83d\ude00": "Emoji: Grinning Face",
    "\u0080": "Control",
    "\u00f6": "Latin Small Letter O With Diaeresis"
  })";
  const std::string expected =
      "{\"\\r\":\"Carriage Return\",\"1\":\"One\",\"\xC2\x80\":\"Control\","
      "\"\xC3\xB6\":\"Latin Small Letter O With Diaeresis\",\"\xE2\x82\xAC\":\"Euro Sign\","
      "\"\xF0\x9F\x98\x80\":\"Emoji: Grinning Face\","
      "\"\xEF\xAC\xB3\":\"Hebrew Letter Dalet With Dagesh\"}";
  // Note the emoji (UTF-16 D83D DE00) before U+FB33, unlike UTF-8 byte order.
  EXPECT_EQ(Canonicalize(ParseStrictJsonOrThrow(input, "test")), expected);
}

TEST(CanonicalJson, StringEscapes) {
  EXPECT_EQ(Canonicalize(json(std::string("a\x01\x1f\b\t\n\f\r\"\\/\x7f"))),
            "\"a\\u0001\\u001f\\b\\t\\n\\f\\r\\\"\\\\/\x7f\"");
  EXPECT_THROW(Canonicalize(json(std::string("\xC3\x28"))), InputError);      // invalid UTF-8
  EXPECT_THROW(Canonicalize(json(std::string("\xED\xA0\x80"))), InputError);  // surrogate
  EXPECT_THROW(Canonicalize(json(std::string("\xC0\xAF"))), InputError);      // overlong
  EXPECT_THROW(Canonicalize(json(std::string("\xE2\x82"))), InputError);      // truncated
}

TEST(CanonicalJson, CanonicalFormIsAFixedPoint) {
  const std::string input = R"({"b":[1,2.5,{"z":null,"a":"x"}],"a":{"c":1e-9,"b":true}})";
  const std::string once = Canonicalize(ParseStrictJsonOrThrow(input, "t"));
  EXPECT_EQ(once, R"({"a":{"b":true,"c":1e-9},"b":[1,2.5,{"a":"x","z":null}]})");
  EXPECT_EQ(Canonicalize(ParseStrictJsonOrThrow(once, "t")), once);
}

TEST(StrictJson, RefusesDuplicateKeysAtAnyDepth) {
  EXPECT_EQ(ParseStrictJson(R"({"a":1,"a":2})").error, StrictJsonError::kDuplicateKey);
  EXPECT_EQ(ParseStrictJson(R"({"x":{"a":1,"b":2,"a":3}})").error, StrictJsonError::kDuplicateKey);
  EXPECT_EQ(ParseStrictJson(R"([{"a":1},{"a":1,"a":1}])").error, StrictJsonError::kDuplicateKey);
  // The same name in sibling objects is fine.
  EXPECT_TRUE(ParseStrictJson(R"([{"a":1},{"a":1}])").ok());
  EXPECT_TRUE(ParseStrictJson(R"([{"a":1},{"a":{"a":1}}])").ok());
  // An escaped spelling of the same name is the same name.
  EXPECT_EQ(ParseStrictJson(R"({"a":1,"\u0061":2})").error, StrictJsonError::kDuplicateKey);
  const StrictJsonResult r = ParseStrictJson(R"({"phi":1,"phi":2})");
  EXPECT_NE(r.message.find("'phi'"), std::string::npos) << r.message;
}

TEST(StrictJson, RefusesNonFiniteSyntaxAndDepth) {
  EXPECT_EQ(ParseStrictJson(R"({"v":NaN})").error, StrictJsonError::kNonFinite);
  EXPECT_EQ(ParseStrictJson(R"({"v":Infinity})").error, StrictJsonError::kNonFinite);
  EXPECT_EQ(ParseStrictJson(R"({"v":-Infinity})").error, StrictJsonError::kNonFinite);
  EXPECT_EQ(ParseStrictJson(R"({"v":1e999})").error, StrictJsonError::kNonFinite);
  EXPECT_EQ(ParseStrictJson(R"({"v":1} x)").error, StrictJsonError::kSyntax);
  EXPECT_EQ(ParseStrictJson(R"({"v":"\ud800"})").error, StrictJsonError::kSyntax);
  EXPECT_EQ(ParseStrictJson("{\"v\":\"\xC3\x28\"}").error, StrictJsonError::kSyntax);
  EXPECT_EQ(ParseStrictJson("").error, StrictJsonError::kSyntax);
  // nlohmann alone stops at a NUL byte and ignores what follows.
  EXPECT_EQ(ParseStrictJson(std::string("{\"v\":1}\0garbage", 15)).error, StrictJsonError::kSyntax);
  EXPECT_EQ(
      ParseStrictJson(std::string(kMaxJsonDepth + 1, '[') + std::string(kMaxJsonDepth + 1, ']'))
          .error,
      StrictJsonError::kTooDeep);
  EXPECT_TRUE(
      ParseStrictJson(std::string(kMaxJsonDepth, '[') + std::string(kMaxJsonDepth, ']')).ok());
}

}  // namespace
}  // namespace safed::certificates
