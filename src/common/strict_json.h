// Strict reading and exact writing of safed's JSON files (plans, scenarios, system
// descriptions, model.json, certificates).
//
// StrictObject takes the members of one JSON object one at a time and refuses, with an
// InputError located as "<file>: field '<path>'" (path like "obstacles[2].radius_m",
// "x_star[3][2]"), a member that is missing, of the wrong type, not finite, of the wrong
// size, or (Finish) not known. Duplicate members are refused before, by the parse
// (ParseJsonFile / ParseJsonText, common/strict_parse.h ParseStrictJson).
//
// JsonText writes a value with two-space indentation, members sorted by name, arrays of
// scalars on one line, and every double in the shortest form that round-trips
// (FormatDouble, std::to_chars), so reading a file and writing it again gives the same bytes.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <set>
#include <string>
#include <vector>

namespace safed::strict {

// Parses `text` strictly (no duplicate members, no NaN/Infinity); `file` names it in errors.
nlohmann::json ParseJsonText(const std::string& text, const std::string& file);

// The JSON path of member `key` of the object at `path` ("a.b", "a[2]"), and its location
// "<file>: field '<path.key>'", the form every error of this file uses.
std::string FieldPath(const std::string& path, const std::string& key);
std::string FieldWhere(const std::string& file, const std::string& path, const std::string& key);

class StrictObject {
 public:
  // Throws unless `value` is an object. `path` is its JSON path ("" for the root).
  StrictObject(const nlohmann::json& value, std::string file, std::string path);

  bool Has(const std::string& key) const;
  // The member, marked as read; throws when it is missing.
  const nlohmann::json& Take(const std::string& key);
  double Number(const std::string& key);  // finite
  double NumberOr(const std::string& key, double fallback);
  std::int64_t Integer(const std::string& key);
  std::int64_t IntegerOr(const std::string& key, std::int64_t fallback);
  bool Bool(const std::string& key);
  bool BoolOr(const std::string& key, bool fallback);
  std::string String(const std::string& key);
  // A decimal string holding a uint64 (seeds).
  std::uint64_t Uint64String(const std::string& key);
  // An array of finite numbers; `size` >= 0 requires that many.
  std::vector<double> Numbers(const std::string& key, int size = -1);
  Eigen::VectorXd Vector(const std::string& key, int size = -1);
  std::vector<int> Integers(const std::string& key);
  // An array of `rows` (>= 0: exactly; -1: any) arrays of `cols` (-1: any, all equal) numbers.
  Eigen::MatrixXd Rows(const std::string& key, int rows = -1, int cols = -1);
  StrictObject Object(const std::string& key);
  // The elements of an array member, each located as "key[i]".
  std::vector<StrictObject> Objects(const std::string& key);

  // "<file>: field '<path.key>'" (or of the object itself when key is empty).
  std::string Where(const std::string& key = "") const;
  [[noreturn]] void Fail(const std::string& key, const std::string& problem) const;
  // Refuses any member that was not taken.
  void Finish() const;

 private:
  std::string Path(const std::string& key) const;
  const nlohmann::json& value_;
  std::string file_, path_;
  std::set<std::string> taken_;
};

// Pretty JSON text with exact numbers (see the top of this file); ends with a newline.
std::string JsonText(const nlohmann::json& value);

}  // namespace safed::strict
