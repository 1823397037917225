// System descriptions (safed-system/1): strict reading, every validation rule, the built-in
// systems' descriptions, and the user's path with a system of their own: a bundle described
// by a file certifies and inspects with no simulator of that name.
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "common/error.h"
#include "common/file_io.h"
#include "common/strict_json.h"
#include "datasets/generate.h"
#include "datasets/true_system.h"
#include "system/description.h"
#include "tests/cli_test_util.h"

namespace safed {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

json RobotJson() {
  return json::parse(R"({"format": "safed-system/1", "name": "myrobot",
    "states": [{"name": "p", "unit": "m"}, {"name": "heading", "unit": "rad", "angle": true}],
    "inputs": [{"name": "a", "unit": "m/s^2"}],
    "data_domain": {"lower": [-1, -3], "upper": [1, 3]},
    "input_set": {"lower": [-2], "upper": [2]},
    "position_indices": [0]})");
}

void ExpectRefused(const json& j, const std::string& problem, const std::string& location) {
  try {
    SystemDescriptionFromJson(j, "system.json");
    ADD_FAILURE() << "accepted " << j.dump();
  } catch (const InputError& e) {
    EXPECT_NE(e.problem().find(problem), std::string::npos) << e.what();
    EXPECT_EQ(e.location(), location) << e.what();
  }
}

TEST(SystemDescription, ReadsAndWritesTheSameObject) {
  const SystemDescription d = SystemDescriptionFromJson(RobotJson(), "system.json");
  EXPECT_EQ(d.name, "myrobot");
  EXPECT_EQ(d.state_names(), (std::vector<std::string>{"p", "heading"}));
  EXPECT_EQ(d.angle_indices(), std::vector<int>{1});
  EXPECT_EQ(d.DatasetColumns(),
            (std::vector<std::string>{"p", "heading", "a", "xdot_p", "xdot_heading"}));
  EXPECT_EQ(SystemDescriptionToJson(d), RobotJson());
}

TEST(SystemDescription, EveryFaultIsLocated) {
  json j = RobotJson();
  j["mass_kg"] = 3;
  ExpectRefused(j, "unknown", "system.json: field 'mass_kg'");
  j = RobotJson();
  j["format"] = "safed-system/0";
  ExpectRefused(j, "is not 'safed-system/1'", "system.json: field 'format'");
  j = RobotJson();
  j["states"][1]["unit"] = "";
  ExpectRefused(j, "'heading' has an empty unit", "system.json: field 'states[1].unit'");
  j = RobotJson();
  j["states"][1]["colour"] = "red";
  ExpectRefused(j, "unknown", "system.json: field 'states[1].colour'");
  j = RobotJson();
  j["inputs"][0]["name"] = "p";
  ExpectRefused(j, "column 'p' would appear twice", "system.json: field 'inputs[0].name'");
  j = RobotJson();
  j["inputs"][0]["name"] = "xdot_p";
  ExpectRefused(j, "column 'xdot_p' would appear twice", "system.json: field 'states[0].name'");
  j = RobotJson();
  j["states"][0]["name"] = "t";
  ExpectRefused(j, "column 't' would appear twice", "system.json: field 'states[0].name'");
  j = RobotJson();
  j["inputs"][0]["name"] = "segment";
  ExpectRefused(j, "column 'segment' would appear twice", "system.json: field 'inputs[0].name'");
  j = RobotJson();
  j["states"][0]["name"] = "1p";
  ExpectRefused(j, "not an identifier", "system.json: field 'states[0].name'");
  j = RobotJson();
  j["position_indices"] = json::array();
  ExpectRefused(j, "must list 1 to 3 states", "system.json: field 'position_indices'");
  j = RobotJson();
  j["input_set"]["lower"] = {2};
  ExpectRefused(j, "lower 2 is not below upper 2 for 'a'", "system.json: field 'input_set'");
  j = RobotJson();
  j["data_domain"]["upper"] = {1};
  ExpectRefused(j, "expected 2", "system.json: field 'data_domain.upper'");
  j = RobotJson();
  j["data_domain"]["upper"][0] = -1;
  ExpectRefused(j, "lower -1 is not below upper -1 for 'p'", "system.json: field 'data_domain'");
  j = RobotJson();
  j["data_domain"]["upper"][1] = 4;
  ExpectRefused(j, "the angle 'heading' must stay within [-pi, pi]",
                "system.json: field 'data_domain'");
  j = RobotJson();
  j["position_indices"] = {1};
  ExpectRefused(j, "position index 1 is not a distinct, non-angle state index",
                "system.json: field 'position_indices'");
  j = RobotJson();
  j["inputs"] = json::array();
  ExpectRefused(j, "at least one input", "system.json: field 'inputs'");
}

TEST(SystemDescription, BuiltInSystemsDescribeThemselves) {
  for (const std::string& name : TrueSystemNames()) {
    SCOPED_TRACE(name);
    const auto system = MakeTrueSystem(name);
    const SystemDescription d = system->description();
    EXPECT_EQ(d.name, name);
    EXPECT_EQ(d.state_names(), system->state_names());
    EXPECT_EQ(d.input_set.lower, system->input_set().lower);
    EXPECT_EQ(d.data_domain.upper, system->data_domain().upper);
    // What a file holds reads back to the same description.
    EXPECT_EQ(SystemDescriptionToJson(SystemDescriptionFromJson(SystemDescriptionToJson(d), name)),
              SystemDescriptionToJson(d));
  }
  EXPECT_EQ(MakeTrueSystem("jackal")->description().angle_indices(), std::vector<int>{2});
  EXPECT_TRUE(MakeTrueSystem("jackal")->has_terrain());
  EXPECT_FALSE(MakeTrueSystem("quad10d")->has_terrain());
}

// The user's path: the shipped quad10d bundle copied, described as a system of their own, and
// certified on a CSV of that system's columns. No simulator is named "myrobot".
TEST(SystemDescriptionCli, ABundleOfAnUndescribedSystemOfYourOwnCertifies) {
  const std::string root = testing::TestTmpPath("own");
  fs::remove_all(root);
  fs::create_directories(root);
  fs::copy(std::string(SAFED_SOURCE_DIR) + "/models/quad10d", root + "/model");
  SystemDescription d = MakeTrueSystem("quad10d")->description();
  d.name = "myrobot";
  WriteFileAtomic(root + "/system.json", strict::JsonText(SystemDescriptionToJson(d)));
  ASSERT_EQ(testing::RunSafed("model describe --model " + root + "/model --system-file " + root +
                              "/system.json")
                .exit_code,
            0);
  const testing::CliResult inspect = testing::RunSafed("model inspect " + root + "/model");
  EXPECT_EQ(inspect.exit_code, 0) << inspect.err;
  EXPECT_NE(inspect.out.find("model bundle of myrobot"), std::string::npos) << inspect.out;
  EXPECT_NE(inspect.out.find("yaw [rad, angle]"), std::string::npos) << inspect.out;

  // The robot's data: the quad10d simulator's rows under the description's column names,
  // without a manifest (data from elsewhere); seed 33 is the documented certify draw.
  GenerateOptions g;
  g.system = "quad10d";
  g.num_samples = 100000;
  g.seed = 33;
  g.mode = SampleMode::kUniform;
  const GeneratedDataset data = GenerateDataset(g);
  WriteFileAtomic(root + "/log.csv", data.csv);
  ASSERT_EQ(testing::RunSafed("key generate --out " + root + "/k").exit_code, 0);
  const std::string certify = "certify --model " + root + "/model --validation " + root +
                              "/log.csv --key " + root + "/k.key --seed 33 --out " + root +
                              "/cert.json";
  const testing::CliResult r = testing::RunSafed(certify);
  ASSERT_EQ(r.exit_code, 0) << r.out << r.err;
  const testing::CliResult shown = testing::RunSafed("cert show " + root + "/cert.json");
  EXPECT_NE(shown.out.find("myrobot"), std::string::npos) << shown.out;
  EXPECT_EQ(testing::RunSafed("cert verify " + root + "/cert.json --model " + root +
                              "/model --trust " + root + "/k.pub")
                .exit_code,
            0);

  // A CSV missing a column is one located error, exit 2.
  std::string csv = data.csv;
  csv.replace(0, csv.find(','), "position_x");  // "px" renamed
  WriteFileAtomic(root + "/bad.csv", csv);
  testing::ExpectCliError("certify --model " + root + "/model --validation " + root +
                              "/bad.csv --key " + root + "/k.key --out " + root + "/c2.json",
                          2, "column 'position_x' is not a column of system 'myrobot'");
  // A description with an unknown field, and a safed-model/2 bundle, likewise.
  json bad = SystemDescriptionToJson(d);
  bad["wheels"] = 4;
  WriteFileAtomic(root + "/bad_system.json", bad.dump());
  testing::ExpectCliError(
      "model describe --model " + root + "/model --system-file " + root + "/bad_system.json", 2,
      "bad_system.json: field 'wheels'");
  json manifest = json::parse(ReadFileBytes(root + "/model/model.json"));
  manifest["format"] = "safed-model/2";
  manifest["system"] = "quad10d";
  WriteFileAtomic(root + "/model/model.json", manifest.dump(2));
  testing::ExpectCliError("model inspect " + root + "/model", 2,
                          "add the description with `safed model describe --model DIR`");
  manifest["system"] = "myrobot";
  WriteFileAtomic(root + "/model/model.json", manifest.dump(2));
  testing::ExpectCliError("model describe --model " + root + "/model", 2,
                          "names system 'myrobot', which is not built in: give its description "
                          "with --system-file");
  manifest["system"] = "quad10d";
  WriteFileAtomic(root + "/model/model.json", manifest.dump(2));
  ASSERT_EQ(testing::RunSafed("model describe --model " + root + "/model").exit_code, 0);
  EXPECT_EQ(testing::RunSafed("model inspect " + root + "/model").exit_code, 0);
  fs::remove_all(root);
}

}  // namespace
}  // namespace safed
