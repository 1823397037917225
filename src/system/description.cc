#include "system/description.h"

#include <cctype>
#include <cmath>
#include <set>

#include "common/error.h"
#include "common/file_io.h"
#include "common/strict_json.h"

namespace safed {
namespace {

constexpr double kPi = 3.14159265358979323846;

bool IsIdentifier(const std::string& s) {
  if (s.empty() || !(std::isalpha(static_cast<unsigned char>(s[0])) || s[0] == '_')) return false;
  for (const char c : s) {
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_')) return false;
  }
  return true;
}

std::vector<SystemVariable> ReadVariables(strict::StrictObject& o, const std::string& key,
                                          bool states) {
  std::vector<SystemVariable> out;
  for (strict::StrictObject& v : o.Objects(key)) {
    SystemVariable var;
    var.name = v.String("name");
    var.unit = v.String("unit");
    if (states) var.angle = v.BoolOr("angle", false);
    v.Finish();
    out.push_back(var);
  }
  if (out.empty()) o.Fail(key, "must list at least one " + std::string(states ? "state" : "input"));
  return out;
}

Box ReadBox(strict::StrictObject& o, const std::string& key, int dim) {
  strict::StrictObject b = o.Object(key);
  Box box{b.Vector("lower", dim), b.Vector("upper", dim)};
  b.Finish();
  return box;
}

void ValidateBox(const Box& box, const std::vector<SystemVariable>& vars,
                 const std::string& where) {
  for (int i = 0; i < box.dim(); ++i) {
    if (!(box.lower[i] < box.upper[i])) {
      throw InputError("lower " + FormatDouble(box.lower[i]) + " is not below upper " +
                           FormatDouble(box.upper[i]) + " for '" + vars[i].name + "'",
                       where);
    }
    if (vars[i].angle && (box.lower[i] < -kPi || box.upper[i] > kPi)) {
      throw InputError("the angle '" + vars[i].name + "' must stay within [-pi, pi], got [" +
                           FormatDouble(box.lower[i]) + ", " + FormatDouble(box.upper[i]) + "]",
                       where);
    }
  }
}

}  // namespace

void ValidatePositions(const SystemDescription& d, const std::string& where) {
  if (d.position_indices.empty()) return;
  if (d.position_indices.size() > 3) {
    throw InputError("at most 3 position states, got " + std::to_string(d.position_indices.size()),
                     where);
  }
  std::set<int> seen;
  for (const int i : d.position_indices) {
    if (i < 0 || i >= d.state_dim() || !seen.insert(i).second || d.states[i].angle) {
      throw InputError("position index " + std::to_string(i) +
                           " is not a distinct, non-angle state index in [0, " +
                           std::to_string(d.state_dim()) + ")",
                       where);
    }
  }
}

Eigen::VectorXd Box::Sample(Rng& rng) const {
  Eigen::VectorXd p(lower.size());
  for (int i = 0; i < p.size(); ++i) p[i] = rng.Uniform(lower[i], upper[i]);
  return p;
}

std::vector<std::string> SystemDescription::state_names() const {
  std::vector<std::string> out;
  for (const auto& v : states) out.push_back(v.name);
  return out;
}

std::vector<std::string> SystemDescription::input_names() const {
  std::vector<std::string> out;
  for (const auto& v : inputs) out.push_back(v.name);
  return out;
}

std::vector<int> SystemDescription::angle_indices() const {
  std::vector<int> out;
  for (int i = 0; i < state_dim(); ++i) {
    if (states[i].angle) out.push_back(i);
  }
  return out;
}

std::vector<std::string> SystemDescription::DatasetColumns() const {
  std::vector<std::string> out = state_names();
  for (const auto& v : inputs) out.push_back(v.name);
  for (const auto& v : states) out.push_back("xdot_" + v.name);
  return out;
}

void SystemDescription::Validate(const std::string& file, const std::string& path) const {
  const auto where = [&](const std::string& key) { return strict::FieldWhere(file, path, key); };
  if (!IsIdentifier(name))
    throw InputError("name '" + name + "' is not an identifier", where("name"));
  if (states.empty()) throw InputError("must list at least one state", where("states"));
  if (inputs.empty()) throw InputError("must list at least one input", where("inputs"));
  // Every dataset column once: the names, and xdot_<state>; traj and t are the rollout columns.
  std::set<std::string> columns = {"traj", "t", "segment"};
  const auto check = [&](const SystemVariable& v, const std::string& at) {
    if (!IsIdentifier(v.name)) {
      throw InputError("name '" + v.name + "' is not an identifier ([A-Za-z_][A-Za-z0-9_]*)",
                       where(at + ".name"));
    }
    if (!columns.insert(v.name).second) {
      throw InputError(
          "the dataset column '" + v.name +
              "' would appear twice (names must be "
              "distinct, not 'traj', 't' or 'segment', and not 'xdot_' plus a state's name)",
          where(at + ".name"));
    }
    if (v.unit.empty()) throw InputError("'" + v.name + "' has an empty unit", where(at + ".unit"));
  };
  for (int i = 0; i < state_dim(); ++i) check(states[i], "states[" + std::to_string(i) + "]");
  for (int i = 0; i < input_dim(); ++i) check(inputs[i], "inputs[" + std::to_string(i) + "]");
  for (int i = 0; i < state_dim(); ++i) {
    if (!columns.insert("xdot_" + states[i].name).second) {
      throw InputError("the dataset column 'xdot_" + states[i].name + "' would appear twice",
                       where("states[" + std::to_string(i) + "].name"));
    }
  }
  if (data_domain.dim() != state_dim()) {
    throw InputError("has " + std::to_string(data_domain.dim()) + " coordinates, the states " +
                         std::to_string(state_dim()),
                     where("data_domain"));
  }
  if (input_set.dim() != input_dim()) {
    throw InputError("has " + std::to_string(input_set.dim()) + " coordinates, the inputs " +
                         std::to_string(input_dim()),
                     where("input_set"));
  }
  ValidateBox(data_domain, states, where("data_domain"));
  ValidateBox(input_set, inputs, where("input_set"));
  ValidatePositions(*this, where("position_indices"));
}

SystemDescription SystemDescriptionFromJson(const nlohmann::json& j, const std::string& file,
                                            const std::string& path) {
  strict::StrictObject o(j, file, path);
  const std::string format = o.String("format");
  if (format != kSystemFormat) {
    o.Fail("format", "format '" + format + "' is not '" + std::string(kSystemFormat) + "'");
  }
  SystemDescription d;
  d.name = o.String("name");
  d.states = ReadVariables(o, "states", true);
  d.inputs = ReadVariables(o, "inputs", false);
  d.data_domain = ReadBox(o, "data_domain", d.state_dim());
  d.input_set = ReadBox(o, "input_set", d.input_dim());
  if (o.Has("position_indices")) {
    d.position_indices = o.Integers("position_indices");
    if (d.position_indices.empty())
      o.Fail("position_indices", "must list 1 to 3 states (or be absent)");
  }
  o.Finish();
  d.Validate(file, path);
  return d;
}

SystemDescription ReadSystemDescription(const std::string& path) {
  return SystemDescriptionFromJson(strict::ParseJsonText(ReadFileBytes(path), path), path);
}

nlohmann::json SystemDescriptionToJson(const SystemDescription& d) {
  nlohmann::json states = nlohmann::json::array(), inputs = nlohmann::json::array();
  for (const auto& v : d.states) {
    nlohmann::json s = {{"name", v.name}, {"unit", v.unit}};
    if (v.angle) s["angle"] = true;
    states.push_back(s);
  }
  for (const auto& v : d.inputs) inputs.push_back({{"name", v.name}, {"unit", v.unit}});
  const auto box = [](const Box& b) {
    return nlohmann::json{{"lower", std::vector<double>(b.lower.data(), b.lower.data() + b.dim())},
                          {"upper", std::vector<double>(b.upper.data(), b.upper.data() + b.dim())}};
  };
  nlohmann::json j = {{"format", kSystemFormat},
                      {"name", d.name},
                      {"states", states},
                      {"inputs", inputs},
                      {"data_domain", box(d.data_domain)},
                      {"input_set", box(d.input_set)}};
  if (!d.position_indices.empty()) j["position_indices"] = d.position_indices;
  return j;
}

}  // namespace safed
