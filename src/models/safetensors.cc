#include "models/safetensors.h"

#include <algorithm>
#include <cstring>
#include <limits>

#include <nlohmann/json.hpp>

#include "common/error.h"
#include "common/file_io.h"
#include "common/strict_parse.h"

namespace safed {
namespace {

constexpr std::uint64_t kMaxHeaderBytes = 100u << 20;  // as the reference implementation

bool HostIsLittleEndian() {
  const std::uint16_t probe = 1;
  unsigned char first;
  std::memcpy(&first, &probe, 1);
  return first == 1;
}

std::size_t ElementSize(DType dtype) { return dtype == DType::kF64 ? 8 : 4; }

[[noreturn]] void Fail(const std::string& what, const std::string& source) {
  throw InputError(what, source);
}

// Where one tensor's bytes lie in the data buffer.
struct Span {
  std::uint64_t begin, end;
  std::string name;
};

// The JSON header of `bytes` (checked to be an object); sets `*data` to the data buffer after it.
nlohmann::json ReadHeader(std::string_view bytes, const std::string& source,
                          std::string_view* data) {
  if (bytes.size() < 8) {
    Fail("truncated safetensors file (" + std::to_string(bytes.size()) +
             " bytes, the header length alone takes 8)",
         source);
  }
  std::uint64_t header_len = 0;
  std::memcpy(&header_len, bytes.data(), 8);
  if (header_len > kMaxHeaderBytes || header_len > bytes.size() - 8) {
    Fail("header length " + std::to_string(header_len) + " exceeds the file (" +
             std::to_string(bytes.size()) + " bytes)",
         source);
  }
  const std::string_view header_text = bytes.substr(8, header_len);
  *data = bytes.substr(8 + header_len);
  StrictJsonResult parsed = ParseStrictJson(header_text);
  if (!parsed.ok()) Fail(std::string("header is not valid JSON (") + parsed.message + ")", source);
  nlohmann::json header = std::move(parsed.value);
  if (!header.is_object()) Fail("header is not a JSON object", source);
  return header;
}

// Copies the string members of the header's "__metadata__" object into `*metadata`.
void ReadMetadata(const nlohmann::json& entry, const std::string& source,
                  std::map<std::string, std::string>* metadata) {
  if (!entry.is_object()) Fail("__metadata__ is not an object", source);
  for (auto m = entry.begin(); m != entry.end(); ++m) {
    if (!m.value().is_string()) {
      Fail("__metadata__ value of '" + m.key() + "' is not a string", source);
    }
    (*metadata)[m.key()] = m.value().get<std::string>();
  }
}

// The element type a tensor entry's "dtype" names (F64 or F32).
DType ParseDType(const nlohmann::json& dtype, const std::string& where) {
  if (!dtype.is_string()) Fail("dtype is not a string", where);
  if (dtype == "F64") return DType::kF64;
  if (dtype == "F32") return DType::kF32;
  Fail("unsupported dtype '" + dtype.get<std::string>() + "' (supported: F64, F32)", where);
}

// Appends the dimensions of a tensor entry's "shape" to `*dims` and returns their product.
std::uint64_t ParseShape(const nlohmann::json& shape, const std::string& where,
                         std::vector<std::int64_t>* dims) {
  if (!shape.is_array()) Fail("shape is not an array", where);
  std::uint64_t count = 1;
  for (const auto& d : shape) {
    if (!d.is_number_unsigned()) Fail("shape entry " + d.dump() + " is not a size", where);
    const std::uint64_t dim = d.get<std::uint64_t>();
    if (dim != 0 && count > std::numeric_limits<std::uint64_t>::max() / 16 / dim) {
      Fail("shape " + shape.dump() + " overflows", where);
    }
    count *= dim;
    dims->push_back(static_cast<std::int64_t>(dim));
  }
  return count;
}

// Decodes `count` little-endian elements of `tensor->dtype` at `p` into tensor->values.
void DecodeValues(const char* p, std::uint64_t count, Tensor* tensor) {
  tensor->values.resize(count);
  for (std::uint64_t i = 0; i < count; ++i) {
    if (tensor->dtype == DType::kF64) {
      std::memcpy(&tensor->values[i], p + 8 * i, 8);
    } else {
      float f;
      std::memcpy(&f, p + 4 * i, 4);
      tensor->values[i] = f;
    }
  }
}

// The tensor `name` a header entry describes, read from `data`; appends its bytes' span.
Tensor ParseTensor(const std::string& name, const nlohmann::json& entry, std::string_view data,
                   const std::string& where, std::vector<Span>* spans) {
  if (!entry.is_object() || !entry.contains("dtype") || !entry.contains("shape") ||
      !entry.contains("data_offsets") || entry.size() != 3) {
    Fail("entry must have exactly dtype, shape and data_offsets", where);
  }
  Tensor tensor;
  tensor.dtype = ParseDType(entry["dtype"], where);
  const nlohmann::json& shape = entry["shape"];
  const std::uint64_t count = ParseShape(shape, where, &tensor.shape);
  const nlohmann::json& offsets = entry["data_offsets"];
  if (!offsets.is_array() || offsets.size() != 2 || !offsets[0].is_number_unsigned() ||
      !offsets[1].is_number_unsigned()) {
    Fail("data_offsets must be two non-negative integers", where);
  }
  const std::uint64_t begin = offsets[0].get<std::uint64_t>();
  const std::uint64_t end = offsets[1].get<std::uint64_t>();
  if (begin > end || end > data.size()) {
    Fail("data_offsets [" + std::to_string(begin) + ", " + std::to_string(end) +
             "] out of range (data buffer has " + std::to_string(data.size()) + " bytes)",
         where);
  }
  const std::uint64_t expected = count * ElementSize(tensor.dtype);
  if (end - begin != expected) {
    Fail("shape " + shape.dump() + " of " + DTypeName(tensor.dtype) + " needs " +
             std::to_string(expected) + " bytes, data_offsets give " + std::to_string(end - begin),
         where);
  }
  DecodeValues(data.data() + begin, count, &tensor);
  spans->push_back({begin, end, name});
  return tensor;
}

// Refuses tensors whose data overlap, leave a gap, or leave trailing bytes in the buffer.
void CheckSpans(std::vector<Span>* spans, std::string_view data, const std::string& source) {
  std::sort(spans->begin(), spans->end(), [](const Span& a, const Span& b) {
    return a.begin < b.begin || (a.begin == b.begin && a.end < b.end);
  });
  std::uint64_t covered = 0;
  for (const Span& s : *spans) {
    if (s.begin < covered) {
      Fail("data of tensor '" + s.name + "' overlaps the previous tensor", source);
    }
    if (s.begin > covered) {
      Fail("gap in the data buffer before tensor '" + s.name + "'", source);
    }
    covered = s.end;
  }
  if (covered != data.size()) {
    Fail("data buffer has " + std::to_string(data.size() - covered) +
             " trailing bytes not owned by any tensor",
         source);
  }
}

}  // namespace

const char* DTypeName(DType dtype) { return dtype == DType::kF64 ? "F64" : "F32"; }

std::int64_t Tensor::num_elements() const {
  std::int64_t n = 1;
  for (std::int64_t d : shape) n *= d;
  return n;
}

SafetensorsFile ParseSafetensors(std::string_view bytes, const std::string& source) {
  SAFED_CHECK(HostIsLittleEndian(), "safetensors I/O assumes a little-endian host");
  std::string_view data;
  const nlohmann::json header = ReadHeader(bytes, source, &data);

  SafetensorsFile file;
  std::vector<Span> spans;
  for (auto it = header.begin(); it != header.end(); ++it) {
    const std::string& name = it.key();
    const nlohmann::json& entry = it.value();
    if (name == "__metadata__") {
      ReadMetadata(entry, source, &file.metadata);
      continue;
    }
    const std::string where = source + ": tensor '" + name + "'";
    Tensor tensor = ParseTensor(name, entry, data, where, &spans);
    file.tensors.emplace(name, std::move(tensor));
  }
  CheckSpans(&spans, data, source);
  return file;
}

SafetensorsFile ReadSafetensors(const std::string& path) {
  return ParseSafetensors(ReadFileBytes(path), path);
}

std::string SerializeSafetensors(const SafetensorsFile& file) {
  SAFED_CHECK(HostIsLittleEndian(), "safetensors I/O assumes a little-endian host");
  nlohmann::json header = nlohmann::json::object();
  if (!file.metadata.empty()) header["__metadata__"] = file.metadata;
  std::string data;
  for (const auto& [name, tensor] : file.tensors) {
    if (tensor.num_elements() != static_cast<std::int64_t>(tensor.values.size())) {
      throw InputError("tensor has " + std::to_string(tensor.values.size()) +
                           " values for a shape of " + std::to_string(tensor.num_elements()),
                       "tensor '" + name + "'");
    }
    const std::size_t begin = data.size();
    for (double v : tensor.values) {
      if (tensor.dtype == DType::kF64) {
        data.append(reinterpret_cast<const char*>(&v), 8);
      } else {
        const float f = static_cast<float>(v);
        data.append(reinterpret_cast<const char*>(&f), 4);
      }
    }
    header[name] = {{"dtype", DTypeName(tensor.dtype)},
                    {"shape", tensor.shape},
                    {"data_offsets", {begin, data.size()}}};
  }
  std::string text = header.dump();
  text.append((8 - text.size() % 8) % 8, ' ');
  std::string out(8, '\0');
  const std::uint64_t len = text.size();
  std::memcpy(out.data(), &len, 8);
  return out + text + data;
}

}  // namespace safed
