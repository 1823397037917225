// safetensors reader and writer (format of huggingface/safetensors, as PyTorch's
// `safetensors.torch.save_file` writes it):
//   8 bytes   little-endian uint64 N, the header length
//   N bytes   UTF-8 JSON object: {"__metadata__": {str: str}, name: {"dtype": "F64"|"F32",
//             "shape": [d0, d1, ...], "data_offsets": [begin, end]}, ...}, space-padded
//   rest      the tensors' little-endian bytes; offsets are relative to the start of this
//             buffer, must cover it exactly, without gaps or overlaps.
// Only F64 and F32 are supported (others are refused by name). Values are held as double;
// F32 tensors are widened exactly on read and rounded to nearest on write.
//
// Every malformed input throws InputError naming the source and the offending entry; parsing
// never reads outside the given bytes.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <string_view>
#include <vector>

namespace safed {

enum class DType { kF32, kF64 };
const char* DTypeName(DType dtype);

struct Tensor {
  DType dtype = DType::kF64;
  std::vector<std::int64_t> shape;
  std::vector<double> values;  // row-major (C order), product(shape) entries
  std::int64_t num_elements() const;
};

struct SafetensorsFile {
  std::map<std::string, Tensor> tensors;
  std::map<std::string, std::string> metadata;  // "__metadata__", kept verbatim
};

SafetensorsFile ParseSafetensors(std::string_view bytes, const std::string& source);
SafetensorsFile ReadSafetensors(const std::string& path);

// Serialises with tensors in name order, the header padded with spaces to a multiple of 8.
// Throws InputError if a tensor's value count does not match its shape.
std::string SerializeSafetensors(const SafetensorsFile& file);

}  // namespace safed
