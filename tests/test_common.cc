// common: SHA-256 against FIPS 180-4 vectors, shortest round-trip formatting, the portable
// RNG, atomic writes.
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <Eigen/Core>
#include <cmath>
#include <cstdio>
#include <limits>
#include <string>

#include "common/error.h"
#include "common/file_io.h"
#include "common/rng.h"
#include "common/sha256.h"
#include "tests/matrix_compare.h"

namespace safed {
namespace {

using testing::CompareMatrices;

// Caller data in messages reaches the terminal escaped: control characters (ESC of a colour
// sequence, CR, NUL, DEL, the C1 controls) and bytes outside well-formed UTF-8 (0xff, an
// overlong form, a surrogate, a cut sequence) as \xNN, the backslash doubled; printable ASCII
// and well-formed UTF-8 kept.
TEST(EscapeForTerminal, ControlsAndIllFormedBytesAreEscapedTextIsKept) {
  EXPECT_EQ(EscapeForTerminal("model.json: field 'name'"), "model.json: field 'name'");
  EXPECT_EQ(EscapeForTerminal("caf\xc3\xa9 \xe2\x82\xac \xf0\x9f\x98\x80"),
            "caf\xc3\xa9 \xe2\x82\xac \xf0\x9f\x98\x80");
  EXPECT_EQ(EscapeForTerminal("\x1b[31mred\x1b[0m"), "\\x1b[31mred\\x1b[0m");
  EXPECT_EQ(EscapeForTerminal(std::string("a\0b\r\n\x7f", 6)), "a\\x00b\\x0d\\x0a\\x7f");
  EXPECT_EQ(EscapeForTerminal("\xff"), "\\xff");
  EXPECT_EQ(EscapeForTerminal("\xc2\x9b"), "\\xc2\\x9b");           // C1 CSI
  EXPECT_EQ(EscapeForTerminal("\xc0\xaf"), "\\xc0\\xaf");           // overlong '/'
  EXPECT_EQ(EscapeForTerminal("\xed\xa0\x80"), "\\xed\\xa0\\x80");  // a surrogate
  EXPECT_EQ(EscapeForTerminal("ok\xe2\x82"), "ok\\xe2\\x82");       // cut off
  EXPECT_EQ(EscapeForTerminal("a\\b"), "a\\\\b");
}

TEST(Sha256, Fips180Vectors) {
  EXPECT_EQ(Sha256Hex(""), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  EXPECT_EQ(Sha256Hex("abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  EXPECT_EQ(Sha256Hex("abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq"),
            "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
}

TEST(Sha256, IsSha256HexAcceptsOnlyWhatSha256HexWrites) {
  const std::string d = Sha256Hex("abc");
  EXPECT_TRUE(IsSha256Hex(d));
  EXPECT_FALSE(IsSha256Hex(d.substr(1)));
  EXPECT_FALSE(IsSha256Hex(d + "0"));
  std::string upper = d;
  upper[0] = 'B';
  EXPECT_FALSE(IsSha256Hex(upper));
  std::string g = d;
  g[5] = 'g';
  EXPECT_FALSE(IsSha256Hex(g));
  EXPECT_FALSE(IsSha256Hex(""));
}

TEST(FormatDouble, ShortestRoundTrip) {
  EXPECT_EQ(FormatDouble(0.1), "0.1");
  EXPECT_EQ(FormatDouble(-3e-7), "-3e-07");
  EXPECT_EQ(FormatDouble(1.0), "1");
  EXPECT_EQ(FormatDouble(0.1 + 0.2), "0.30000000000000004");
  Rng rng(7);
  for (int i = 0; i < 10000; ++i) {
    const double v = std::ldexp(rng.Uniform(-1, 1), static_cast<int>(rng.UniformIndex(200)) - 100);
    EXPECT_EQ(std::stod(FormatDouble(v)), v);
  }
}

TEST(Rng, SameSeedSameStreamDifferentSeedDifferent) {
  Rng a(42), b(42), c(43);
  bool differs = false;
  for (int i = 0; i < 100; ++i) {
    const double x = a.Uniform01();
    EXPECT_EQ(x, b.Uniform01());
    differs |= x != c.Uniform01();
  }
  EXPECT_TRUE(differs);
}

TEST(Rng, PortableFirstWords) {
  // std::mt19937_64 is specified by the standard: its 10000th output from the default seed
  // 5489 is 9981545732273789042 ([rand.predef]). Our variates are built from these words.
  Rng rng(5489);
  std::uint64_t w = 0;
  for (int i = 0; i < 10000; ++i) w = rng.NextWord();
  EXPECT_EQ(w, 9981545732273789042ull);
}

TEST(Rng, UniformRangeAndMean) {
  Rng rng(1);
  constexpr int kDraws = 100000;
  double sum = 0.0;
  for (int i = 0; i < kDraws; ++i) {
    const double u = rng.Uniform(-2.0, 3.0);
    ASSERT_GE(u, -2.0);
    ASSERT_LT(u, 3.0);
    sum += u;
  }
  // Mean 0.5, sd 5/sqrt(12); 5 standard errors of the mean.
  EXPECT_NEAR(sum / kDraws, 0.5, 5.0 * (5.0 / std::sqrt(12.0)) / std::sqrt(kDraws));
}

TEST(Rng, UniformIndexCoversRange) {
  Rng rng(3);
  int counts[5] = {0, 0, 0, 0, 0};
  for (int i = 0; i < 5000; ++i) ++counts[rng.UniformIndex(5)];
  for (int c : counts) EXPECT_GT(c, 800);  // expected 1000, sd 28
}

TEST(FileIo, AtomicWriteAndRead) {
  const std::string path = ::testing::TempDir() + "/safed_atomic.txt";
  WriteFileAtomic(path, "hello\n");
  EXPECT_EQ(ReadFileBytes(path), "hello\n");
  WriteFileAtomic(path, "replaced");
  EXPECT_EQ(ReadFileBytes(path), "replaced");
  EXPECT_EQ(Sha256HexOfFile(path), Sha256Hex("replaced"));
  std::remove(path.c_str());
}

TEST(FileIo, UnwritablePathThrowsAndLeavesNothing) {
  try {
    WriteFileAtomic("/nonexistent/dir/out.txt", "x");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_EQ(e.location(), "/nonexistent/dir/out.txt");
    EXPECT_NE(e.problem().find("cannot write file"), std::string::npos);
  }
  EXPECT_THROW(CheckWritablePath("/nonexistent/dir/out.txt"), InputError);
  EXPECT_THROW(CheckWritablePath(::testing::TempDir()), InputError);  // a directory
  EXPECT_THROW(CheckWritablePath(""), InputError);
  EXPECT_NO_THROW(CheckWritablePath(::testing::TempDir() + "/new_file.csv"));
  struct stat st;
  EXPECT_NE(::stat((::testing::TempDir() + "/new_file.csv").c_str(), &st), 0);  // not created
}

// CompareMatrices (tests/matrix_compare.h), the assertion the other suites compare Eigen
// matrices with: shapes first, then every entry within an absolute tolerance (inclusive), a NaN
// never within it, and a message that locates the worst entry.
bool MessageHas(const ::testing::AssertionResult& r, const std::string& part) {
  return std::string(r.message()).find(part) != std::string::npos;
}

TEST(CompareMatrices, EqualMatricesPass) {
  Eigen::MatrixXd a(2, 3);
  a << 1, -2, 3.5, 0, 1e300, -1e-300;
  EXPECT_TRUE(CompareMatrices(a, a, 0.0));
  EXPECT_TRUE(CompareMatrices(a, Eigen::MatrixXd(a), 1e-12));
  EXPECT_TRUE(CompareMatrices(Eigen::MatrixXd(0, 0), Eigen::MatrixXd(0, 0), 0.0));
  // Fixed-size vectors and expressions convert.
  EXPECT_TRUE(
      CompareMatrices(Eigen::Vector3d(1, 2, 3), (Eigen::VectorXd(3) << 1, 2, 3).finished(), 0.0));
  EXPECT_TRUE(CompareMatrices(2 * a, a + a, 0.0));
}

TEST(CompareMatrices, ShapeMismatchFailsNamingBothShapes) {
  const ::testing::AssertionResult r =
      CompareMatrices(Eigen::MatrixXd::Zero(2, 3), Eigen::MatrixXd::Zero(3, 2), 1.0);
  EXPECT_FALSE(r);
  EXPECT_TRUE(MessageHas(r, "2x3")) << r.message();
  EXPECT_TRUE(MessageHas(r, "3x2")) << r.message();
  // A row against a column of the same entries is a different shape too.
  const ::testing::AssertionResult v = CompareMatrices(
      Eigen::RowVector3d(1, 2, 3), Eigen::Vector3d(1, 2, 3), std::numeric_limits<double>::max());
  EXPECT_FALSE(v);
  EXPECT_TRUE(MessageHas(v, "1x3")) << v.message();
  EXPECT_TRUE(MessageHas(v, "3x1")) << v.message();
}

TEST(CompareMatrices, OneEntryOffFailsNamingItsPositionAndTheCount) {
  Eigen::MatrixXd expected(2, 3);
  expected << 1, 2, 3, 4, 5, 6;
  Eigen::MatrixXd actual = expected;
  actual(1, 2) += 1e-3;
  const ::testing::AssertionResult r = CompareMatrices(actual, expected, 1e-6);
  EXPECT_FALSE(r);
  EXPECT_TRUE(MessageHas(r, "(1, 2)")) << r.message();
  EXPECT_TRUE(MessageHas(r, "1 of 6 entries")) << r.message();
  EXPECT_TRUE(CompareMatrices(actual, expected, 2e-3));
  // Two entries off: the count is 2 and the larger difference is the one named.
  actual(0, 1) -= 0.5;
  const ::testing::AssertionResult two = CompareMatrices(actual, expected, 1e-6);
  EXPECT_FALSE(two);
  EXPECT_TRUE(MessageHas(two, "2 of 6 entries")) << two.message();
  EXPECT_TRUE(MessageHas(two, "(0, 1)")) << two.message();
}

TEST(CompareMatrices, ToleranceIsInclusive) {
  // 1.5 - 1.0 is exactly 0.5.
  EXPECT_TRUE(CompareMatrices(Eigen::Vector2d(1.5, 0), Eigen::Vector2d(1.0, 0), 0.5));
  EXPECT_FALSE(CompareMatrices(Eigen::Vector2d(1.5, 0), Eigen::Vector2d(1.0, 0), 0.25));
}

TEST(CompareMatrices, NanIsNeverWithinTolerance) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  const Eigen::Vector3d finite(1, 2, 3);
  const Eigen::Vector3d with_nan(1, nan, 3);
  const ::testing::AssertionResult r = CompareMatrices(with_nan, finite, inf);
  EXPECT_FALSE(r);
  EXPECT_TRUE(MessageHas(r, "(1, 0)")) << r.message();
  EXPECT_TRUE(MessageHas(r, "1 of 3 entries")) << r.message();
  EXPECT_FALSE(CompareMatrices(finite, with_nan, inf));
  EXPECT_FALSE(CompareMatrices(with_nan, with_nan, inf));  // NaN against NaN too
}

TEST(CompareMatrices, ZeroToleranceAcceptsIdenticalAndRefusesOneUlp) {
  Eigen::MatrixXd a(2, 2);
  a << 1.0, -0.1, 1e10, 3.0;
  EXPECT_TRUE(CompareMatrices(a, a, 0.0));
  for (Eigen::Index k = 0; k < a.size(); ++k) {
    Eigen::MatrixXd b = a;
    b(k) = std::nextafter(a(k), std::numeric_limits<double>::infinity());
    ASSERT_NE(b(k), a(k));
    const ::testing::AssertionResult r = CompareMatrices(b, a, 0.0);
    EXPECT_FALSE(r) << k;
    EXPECT_TRUE(MessageHas(r, "1 of 4 entries")) << r.message();
  }
}

}  // namespace
}  // namespace safed
