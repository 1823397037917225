#include "common/strict_json.h"

#include <charconv>
#include <cmath>
#include <limits>

#include "common/error.h"
#include "common/file_io.h"
#include "common/strict_parse.h"

namespace safed::strict {

using nlohmann::json;

json ParseJsonText(const std::string& text, const std::string& file) {
  return ParseStrictJsonOrThrow(text, file);
}

StrictObject::StrictObject(const json& value, std::string file, std::string path)
    : value_(value), file_(std::move(file)), path_(std::move(path)) {
  if (!value_.is_object()) {
    throw InputError("must be a JSON object", path_.empty() ? file_ : Where());
  }
}

std::string FieldPath(const std::string& path, const std::string& key) {
  if (key.empty()) return path;
  if (path.empty()) return key;
  return key[0] == '[' ? path + key : path + "." + key;
}

std::string FieldWhere(const std::string& file, const std::string& path, const std::string& key) {
  return file + ": field '" + FieldPath(path, key) + "'";
}

std::string StrictObject::Path(const std::string& key) const { return FieldPath(path_, key); }

std::string StrictObject::Where(const std::string& key) const {
  return FieldWhere(file_, path_, key);
}

void StrictObject::Fail(const std::string& key, const std::string& problem) const {
  throw InputError(problem, Where(key));
}

bool StrictObject::Has(const std::string& key) const { return value_.contains(key); }

const json& StrictObject::Take(const std::string& key) {
  const auto it = value_.find(key);
  if (it == value_.end()) Fail(key, "missing member");
  taken_.insert(key);
  return *it;
}

namespace {

double FiniteNumber(const json& v, const StrictObject& o, const std::string& path) {
  if (!v.is_number()) o.Fail(path, "must be a number");
  const double x = v.get<double>();
  if (!std::isfinite(x)) o.Fail(path, "must be finite");
  return x;
}

std::int64_t IntegerOf(const json& v, const StrictObject& o, const std::string& path) {
  if (v.is_number_unsigned() &&
      v.get<std::uint64_t>() >
          static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max())) {
    o.Fail(path, "integer out of range");
  }
  if (!v.is_number_integer()) o.Fail(path, "must be an integer");
  return v.get<std::int64_t>();
}

}  // namespace

double StrictObject::Number(const std::string& key) { return FiniteNumber(Take(key), *this, key); }

double StrictObject::NumberOr(const std::string& key, double fallback) {
  return Has(key) ? Number(key) : fallback;
}

std::int64_t StrictObject::Integer(const std::string& key) {
  return IntegerOf(Take(key), *this, key);
}

std::int64_t StrictObject::IntegerOr(const std::string& key, std::int64_t fallback) {
  return Has(key) ? Integer(key) : fallback;
}

bool StrictObject::Bool(const std::string& key) {
  const json& v = Take(key);
  if (!v.is_boolean()) Fail(key, "must be true or false");
  return v.get<bool>();
}

bool StrictObject::BoolOr(const std::string& key, bool fallback) {
  if (!Has(key)) return fallback;
  const json& v = Take(key);
  if (!v.is_boolean()) Fail(key, "must be true or false");
  return v.get<bool>();
}

std::string StrictObject::String(const std::string& key) {
  const json& v = Take(key);
  if (!v.is_string()) Fail(key, "must be a string");
  return v.get<std::string>();
}

std::uint64_t StrictObject::Uint64String(const std::string& key) {
  const std::string s = String(key);
  std::uint64_t out = 0;
  const auto r = std::from_chars(s.data(), s.data() + s.size(), out);
  if (s.empty() || r.ec != std::errc() || r.ptr != s.data() + s.size() ||
      (s.size() > 1 && s[0] == '0')) {
    Fail(key, "'" + s + "' is not a decimal unsigned 64-bit integer");
  }
  return out;
}

std::vector<double> StrictObject::Numbers(const std::string& key, int size) {
  const json& v = Take(key);
  if (!v.is_array()) Fail(key, "must be an array of numbers");
  if (size >= 0 && static_cast<int>(v.size()) != size) {
    Fail(key, "has " + std::to_string(v.size()) + " entries, expected " + std::to_string(size));
  }
  std::vector<double> out;
  out.reserve(v.size());
  for (std::size_t i = 0; i < v.size(); ++i) {
    out.push_back(FiniteNumber(v[i], *this, key + "[" + std::to_string(i) + "]"));
  }
  return out;
}

Eigen::VectorXd StrictObject::Vector(const std::string& key, int size) {
  const std::vector<double> v = Numbers(key, size);
  return Eigen::Map<const Eigen::VectorXd>(v.data(), static_cast<Eigen::Index>(v.size()));
}

std::vector<int> StrictObject::Integers(const std::string& key) {
  const json& v = Take(key);
  if (!v.is_array()) Fail(key, "must be an array of integers");
  std::vector<int> out;
  for (std::size_t i = 0; i < v.size(); ++i) {
    const std::string p = key + "[" + std::to_string(i) + "]";
    const std::int64_t k = IntegerOf(v[i], *this, p);
    if (k < std::numeric_limits<int>::min() || k > std::numeric_limits<int>::max()) {
      Fail(p, "integer out of range");
    }
    out.push_back(static_cast<int>(k));
  }
  return out;
}

Eigen::MatrixXd StrictObject::Rows(const std::string& key, int rows, int cols) {
  const json& v = Take(key);
  if (!v.is_array()) Fail(key, "must be an array of rows");
  if (rows >= 0 && static_cast<int>(v.size()) != rows) {
    Fail(key, "has " + std::to_string(v.size()) + " rows, expected " + std::to_string(rows));
  }
  if (cols < 0 && !v.empty()) cols = v[0].is_array() ? static_cast<int>(v[0].size()) : 0;
  Eigen::MatrixXd out(static_cast<Eigen::Index>(v.size()), std::max(cols, 0));
  for (std::size_t i = 0; i < v.size(); ++i) {
    const std::string row = key + "[" + std::to_string(i) + "]";
    if (!v[i].is_array()) Fail(row, "must be an array of numbers");
    if (static_cast<int>(v[i].size()) != cols) {
      Fail(row,
           "has " + std::to_string(v[i].size()) + " entries, expected " + std::to_string(cols));
    }
    for (int j = 0; j < cols; ++j) {
      out(static_cast<Eigen::Index>(i), j) =
          FiniteNumber(v[i][j], *this, row + "[" + std::to_string(j) + "]");
    }
  }
  return out;
}

StrictObject StrictObject::Object(const std::string& key) {
  const json& v = Take(key);
  if (!v.is_object()) Fail(key, "must be a JSON object");
  return StrictObject(v, file_, Path(key));
}

std::vector<StrictObject> StrictObject::Objects(const std::string& key) {
  const json& v = Take(key);
  if (!v.is_array()) Fail(key, "must be an array of objects");
  std::vector<StrictObject> out;
  for (std::size_t i = 0; i < v.size(); ++i) {
    const std::string p = key + "[" + std::to_string(i) + "]";
    if (!v[i].is_object()) Fail(p, "must be a JSON object");
    out.emplace_back(v[i], file_, Path(p));
  }
  return out;
}

void StrictObject::Finish() const {
  for (auto it = value_.begin(); it != value_.end(); ++it) {
    if (!taken_.count(it.key())) Fail(it.key(), "unknown member");
  }
}

namespace {

void Write(const json& v, int indent, std::string* out) {
  const std::string pad(2 * (indent + 1), ' '), close_pad(2 * indent, ' ');
  switch (v.type()) {
    case json::value_t::object: {
      if (v.empty()) {
        *out += "{}";
        return;
      }
      *out += "{\n";
      bool first = true;
      for (auto it = v.begin(); it != v.end(); ++it) {
        if (!first) *out += ",\n";
        first = false;
        *out += pad + json(it.key()).dump() + ": ";
        Write(it.value(), indent + 1, out);
      }
      *out += "\n" + close_pad + "}";
      return;
    }
    case json::value_t::array: {
      bool scalars = true;
      for (const json& e : v) scalars = scalars && !e.is_structured();
      if (scalars) {
        *out += "[";
        for (std::size_t i = 0; i < v.size(); ++i) {
          if (i) *out += ", ";
          Write(v[i], indent + 1, out);
        }
        *out += "]";
        return;
      }
      *out += "[\n";
      for (std::size_t i = 0; i < v.size(); ++i) {
        if (i) *out += ",\n";
        *out += pad;
        Write(v[i], indent + 1, out);
      }
      *out += "\n" + close_pad + "]";
      return;
    }
    case json::value_t::number_float: {
      const double x = v.get<double>();
      *out += FormatDouble(x == 0.0 ? 0.0 : x);  // -0 is written 0
      return;
    }
    default:
      *out += v.dump();  // strings (escaped), integers, booleans, null
  }
}

}  // namespace

std::string JsonText(const json& value) {
  std::string out;
  Write(value, 0, &out);
  return out + "\n";
}

}  // namespace safed::strict
