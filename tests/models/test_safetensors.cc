// safetensors: round trips, and every malformed input refused without reading out of bounds.
#include <gtest/gtest.h>

#include <cstring>

#include "common/error.h"
#include "models/safetensors.h"

namespace safed {
namespace {

// Builds a file from a header text and a data buffer, exactly as the format specifies.
std::string MakeFile(const std::string& header, const std::string& data) {
  std::string out(8, '\0');
  const std::uint64_t n = header.size();
  std::memcpy(out.data(), &n, 8);
  return out + header + data;
}

std::string Doubles(std::initializer_list<double> v) {
  std::string s;
  for (double d : v) s.append(reinterpret_cast<const char*>(&d), 8);
  return s;
}

void ExpectRefused(const std::string& bytes, const std::string& fragment) {
  try {
    ParseSafetensors(bytes, "t.safetensors");
    FAIL() << "accepted; expected: " << fragment;
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
  }
}

TEST(Safetensors, ParsesAHandBuiltFile) {
  const std::string header =
      R"({"__metadata__":{"format":"pt"},"a":{"dtype":"F64","shape":[2],"data_offsets":[0,16]},)"
      R"("b":{"dtype":"F32","shape":[1,1],"data_offsets":[16,20]}})";
  const float f = 0.1f;
  std::string data = Doubles({1.5, -2.0});
  data.append(reinterpret_cast<const char*>(&f), 4);
  const SafetensorsFile file = ParseSafetensors(MakeFile(header, data), "t");
  ASSERT_EQ(file.tensors.size(), 2u);
  EXPECT_EQ(file.metadata.at("format"), "pt");
  EXPECT_EQ(file.tensors.at("a").values, (std::vector<double>{1.5, -2.0}));
  EXPECT_EQ(file.tensors.at("b").dtype, DType::kF32);
  EXPECT_EQ(file.tensors.at("b").values[0], static_cast<double>(0.1f));
  EXPECT_EQ(file.tensors.at("b").shape, (std::vector<std::int64_t>{1, 1}));
}

TEST(Safetensors, RoundTripsF64ExactlyAndF32ByRounding) {
  SafetensorsFile file;
  file.metadata["k"] = "v";
  file.tensors["0.weight"] = {DType::kF64, {2, 3}, {1, 2, 3, 4, 5, 0.1}};
  file.tensors["0.bias"] = {DType::kF32, {2}, {0.1, -7}};
  file.tensors["empty"] = {DType::kF64, {0}, {}};
  const std::string bytes = SerializeSafetensors(file);
  std::uint64_t header_len;
  std::memcpy(&header_len, bytes.data(), 8);
  EXPECT_EQ(header_len % 8, 0u);  // data starts 8-byte aligned
  const SafetensorsFile back = ParseSafetensors(bytes, "t");
  EXPECT_EQ(back.metadata, file.metadata);
  EXPECT_EQ(back.tensors.at("0.weight").values, file.tensors.at("0.weight").values);
  EXPECT_EQ(back.tensors.at("0.bias").values[0], static_cast<double>(0.1f));
  EXPECT_EQ(back.tensors.at("empty").values.size(), 0u);
  EXPECT_EQ(SerializeSafetensors(back), bytes);
}

TEST(Safetensors, TruncatedFile) {
  ExpectRefused("", "truncated");
  ExpectRefused(std::string(7, '\0'), "truncated");
  const std::string good =
      SerializeSafetensors(SafetensorsFile{{{"a", {DType::kF64, {2}, {1, 2}}}}, {}});
  ExpectRefused(good.substr(0, good.size() - 1), "data_offsets");
}

TEST(Safetensors, HeaderLongerThanFile) {
  std::string bytes = MakeFile("{}", "");
  const std::uint64_t huge = 1000;
  std::memcpy(bytes.data(), &huge, 8);
  ExpectRefused(bytes, "header length 1000 exceeds the file");
  const std::uint64_t enormous = ~0ull;
  std::memcpy(bytes.data(), &enormous, 8);
  ExpectRefused(bytes, "exceeds the file");
}

TEST(Safetensors, BadJson) {
  ExpectRefused(MakeFile("{not json", ""), "not valid JSON");
  ExpectRefused(MakeFile("[1,2]", ""), "not a JSON object");
  ExpectRefused(MakeFile(R"({"__metadata__":{"a":1}})", ""), "is not a string");
}

TEST(Safetensors, OffsetsOutOfRange) {
  ExpectRefused(
      MakeFile(R"({"a":{"dtype":"F64","shape":[2],"data_offsets":[0,24]}})", Doubles({1, 2})),
      "out of range");
  ExpectRefused(MakeFile(R"({"a":{"dtype":"F64","shape":[0],"data_offsets":[9,8]}})", ""),
                "out of range");
  ExpectRefused(MakeFile(R"({"a":{"dtype":"F64","shape":[1],"data_offsets":[-8,0]}})", ""),
                "two non-negative integers");
}

TEST(Safetensors, OverlappingAndGappedOffsets) {
  ExpectRefused(MakeFile(R"({"a":{"dtype":"F64","shape":[2],"data_offsets":[0,16]},)"
                         R"("b":{"dtype":"F64","shape":[1],"data_offsets":[8,16]}})",
                         Doubles({1, 2})),
                "overlaps");
  ExpectRefused(
      MakeFile(R"({"a":{"dtype":"F64","shape":[1],"data_offsets":[8,16]}})", Doubles({1, 2})),
      "gap");
  ExpectRefused(
      MakeFile(R"({"a":{"dtype":"F64","shape":[1],"data_offsets":[0,8]}})", Doubles({1, 2})),
      "trailing bytes");
}

TEST(Safetensors, UnknownDtype) {
  ExpectRefused(
      MakeFile(R"({"a":{"dtype":"BF16","shape":[1],"data_offsets":[0,2]}})", std::string(2, '\0')),
      "unsupported dtype 'BF16'");
}

TEST(Safetensors, ShapeProductNotMatchingByteCount) {
  ExpectRefused(
      MakeFile(R"({"a":{"dtype":"F64","shape":[3],"data_offsets":[0,16]}})", Doubles({1, 2})),
      "needs 24 bytes");
  ExpectRefused(MakeFile(R"({"a":{"dtype":"F64","shape":[4294967296,4294967296],)"
                         R"("data_offsets":[0,16]}})",
                         Doubles({1, 2})),
                "overflows");
  ExpectRefused(
      MakeFile(R"({"a":{"dtype":"F64","shape":[2.5],"data_offsets":[0,16]}})", Doubles({1, 2})),
      "not a size");
}

TEST(Safetensors, MalformedEntry) {
  ExpectRefused(MakeFile(R"({"a":{"dtype":"F64","shape":[2]}})", Doubles({1, 2})),
                "exactly dtype, shape and data_offsets");
  ExpectRefused(
      MakeFile(R"({"a":{"dtype":"F64","shape":[2],"data_offsets":[0,16],"x":1}})", Doubles({1, 2})),
      "exactly dtype, shape and data_offsets");
}

TEST(Safetensors, SerializeChecksValueCount) {
  SafetensorsFile file;
  file.tensors["a"] = {DType::kF64, {3}, {1, 2}};
  EXPECT_THROW(SerializeSafetensors(file), InputError);
}

}  // namespace
}  // namespace safed
