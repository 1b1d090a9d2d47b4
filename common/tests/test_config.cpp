#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "gcslam/common/config.hpp"

using gcslam::config::Config;
using gcslam::config::ConfigError;

namespace {
struct Params {
  double voxel = 0.5;
  int iterations = 10;
  bool enabled = true;
  std::string name = "a";
  std::vector<double> lever = {0, 0, 0};
  static Params fromYaml(const gcslam::config::Section& s) {
    Params p;
    s.get("voxel", p.voxel).get("iterations", p.iterations).get("enabled", p.enabled);
    s.get("name", p.name).get("lever", p.lever);
    s.checkNoUnknownKeys();
    return p;
  }
};

std::string errorOf(const std::string& yaml, const std::vector<std::string>& sets = {}) {
  try {
    auto c = Config::fromText(yaml, "test.yaml");
    for (const auto& s : sets) c.applyOverride(s);
    Params::fromYaml(c.section("odometry"));
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}
}  // namespace

TEST(Config, ReadsTypedValuesAndKeepsDefaults) {
  auto c = Config::fromText("odometry:\n  voxel: 0.25\n  enabled: false\n  lever: [1, 2.5, -3]\n",
                            "t");
  const auto p = Params::fromYaml(c.section("odometry"));
  EXPECT_DOUBLE_EQ(p.voxel, 0.25);
  EXPECT_EQ(p.iterations, 10);
  EXPECT_FALSE(p.enabled);
  EXPECT_EQ(p.name, "a");
  ASSERT_EQ(p.lever.size(), 3u);
  EXPECT_DOUBLE_EQ(p.lever[1], 2.5);
  EXPECT_DOUBLE_EQ(p.lever[2], -3);
}

TEST(Config, AbsentSectionGivesDefaults) {
  auto c = Config::fromText("other: {}\n", "t");
  const auto p = Params::fromYaml(c.section("odometry"));
  EXPECT_DOUBLE_EQ(p.voxel, 0.5);
}

TEST(Config, RejectsUnknownKeyNamingIt) {
  const std::string e = errorOf("odometry:\n  voxle: 0.3\n");
  EXPECT_NE(e.find("unknown key 'odometry.voxle'"), std::string::npos) << e;
  EXPECT_NE(e.find("test.yaml"), std::string::npos) << e;
  EXPECT_NE(e.find("voxel"), std::string::npos) << "lists the known keys: " << e;
}

TEST(Config, RejectsMistypedValues) {
  EXPECT_NE(errorOf("odometry:\n  voxel: abc\n").find("expected a number"), std::string::npos);
  EXPECT_NE(errorOf("odometry:\n  iterations: 2.5\n").find("expected an integer"),
            std::string::npos);
  EXPECT_NE(errorOf("odometry:\n  enabled: yes please\n").find("true or false"),
            std::string::npos);
  EXPECT_NE(errorOf("odometry:\n  lever: 3\n").find("expected a list"), std::string::npos);
  EXPECT_NE(errorOf("odometry:\n  voxel: [1, 2]\n").find("expected a value"), std::string::npos);
}

TEST(Config, OverridesApplyAndAreChecked) {
  auto c = Config::fromText("odometry:\n  voxel: 0.25\n", "t");
  c.applyOverride("odometry.voxel=0.75");
  c.applyOverride("odometry.lever=[4, 5, 6]");
  c.applyOverride("odometry.name=hello");
  const auto p = Params::fromYaml(c.section("odometry"));
  EXPECT_DOUBLE_EQ(p.voxel, 0.75);
  EXPECT_DOUBLE_EQ(p.lever[0], 4);
  EXPECT_EQ(p.name, "hello");
  EXPECT_NE(errorOf("odometry: {}\n", {"odometry.bogus=1"}).find("unknown key"),
            std::string::npos);
  EXPECT_NE(errorOf("odometry: {}\n", {"odometry.voxel=x"}).find("expected a number"),
            std::string::npos);
  EXPECT_THROW(c.applyOverride("novalue"), ConfigError);
  EXPECT_THROW(c.applyOverride("odometry.voxel.sub=1"), ConfigError);
}

TEST(Config, TopLevelKeysAreChecked) {
  auto c = Config::fromText("odometry: {}\nodometyr: {}\n", "t.yaml");
  try {
    c.checkTopLevelKeys({"odometry"});
    FAIL() << "expected an error";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("unknown section 'odometyr'"), std::string::npos);
  }
}

TEST(Config, EffectiveValuesAreRecordedAndRoundTrip) {
  // Empty lists and empty sections too: MRPT writes both as a bare "key:", which it cannot read.
  auto c = Config::fromText("modules: []\nodometry:\n  voxel: 0.25\n  lever: [1, 2, 3]\ngravity: {}\n", "t");
  const auto s = c.section("odometry");
  Params::fromYaml(s);
  bool found = false;
  for (const auto& line : s.effective()) found |= line == "odometry.voxel = 0.25";
  EXPECT_TRUE(found);
  auto again = Config::fromText(c.toYaml(), "again");
  EXPECT_DOUBLE_EQ(Params::fromYaml(again.section("odometry")).voxel, 0.25);
  EXPECT_DOUBLE_EQ(Params::fromYaml(again.section("odometry")).lever[2], 3);
  EXPECT_TRUE(again.root()["modules"].isSequence()) << c.toYaml();
  EXPECT_TRUE(again.has("gravity")) << c.toYaml();
  EXPECT_NO_THROW(again.section("gravity").checkNoUnknownKeys());
}

TEST(Config, MissingFileAndBadYamlAreClear) {
  try {
    Config::fromFile("/nonexistent/x.yaml");
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/x.yaml"), std::string::npos);
  }
  EXPECT_THROW(Config::fromText("- a\n- b\n", "list.yaml"), ConfigError);
}

namespace {
/// A valid config of a few sections, then `tail` appended.
std::string fileError(const std::string& tail, const std::string& name = "cfg") {
  const auto p = std::filesystem::temp_directory_path() / ("gcslam_cfg_" + name + ".yaml");
  {
    std::ofstream out(p, std::ios::binary);
    out << "modules: [odometry]\nodometry:\n  voxel: 0.4\n  iterations: 3\ngraph:\n  mode: batch\n" << tail;
  }
  std::string err;
  try {
    Config::fromFile(p);
  } catch (const ConfigError& e) {
    err = e.what();
  }
  std::filesystem::remove(p);
  return err;
}
}  // namespace

TEST(Config, ASyntaxErrorAnywhereRefusesTheWholeFile) {
  // Defect: a tab or an unclosed brace printed a parser message and the run went on with the
  // keys before the error only.
  EXPECT_EQ(fileError(""), "");
  const std::string tab = fileError("mapping:\n\tvoxel_m: 0.1\n", "tab");
  EXPECT_NE(tab.find("gcslam_cfg_tab.yaml:8"), std::string::npos) << tab;
  EXPECT_NE(tab.find("syntax error"), std::string::npos) << tab;
  const std::string brace = fileError("mapping: {voxel_m: 0.1\n", "brace");
  EXPECT_NE(brace.find("syntax error"), std::string::npos) << brace;
  // An error on the very last line.
  const std::string last = fileError("scancontext:\n  rings: 20\n  sectors: [60\n", "last");
  EXPECT_NE(last.find("gcslam_cfg_last.yaml:"), std::string::npos) << last;
}

TEST(Config, DuplicateKeysAreRefusedWithTheirLine) {
  const std::string dup = fileError("odometry:\n  voxel: 0.2\n", "dup");
  EXPECT_NE(dup.find("duplicate key 'odometry'"), std::string::npos) << dup;
  EXPECT_NE(dup.find("gcslam_cfg_dup.yaml:7"), std::string::npos) << dup;
  const std::string inner = fileError("mapping:\n  voxel_m: 0.1\n  voxel_m: 0.2\n", "dupinner");
  EXPECT_NE(inner.find("duplicate key 'voxel_m'"), std::string::npos) << inner;
  EXPECT_NE(inner.find(":9:"), std::string::npos) << inner;
}

TEST(Config, EmptyBinaryAndNonMapFilesAreNotConfigs) {
  // Defect: an empty or binary file given as --config was an empty config.
  const auto p = std::filesystem::temp_directory_path() / "gcslam_cfg_odd.yaml";
  auto errorFor = [&](const std::string& content) {
    std::ofstream(p, std::ios::binary | std::ios::trunc) << content;
    try {
      Config::fromFile(p);
    } catch (const ConfigError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_NE(errorFor("").find("empty"), std::string::npos);
  EXPECT_NE(errorFor("# only a comment\n\n").find("empty"), std::string::npos);
  EXPECT_NE(errorFor(std::string("\x7f" "ELF\x02\x01\x01\0\0\0", 10)).find("not a YAML text"), std::string::npos);
  EXPECT_NE(errorFor("\x89PNG\r\n\x1a\n garbage \x01\x02").find(p.string()), std::string::npos);
  EXPECT_NE(errorFor("just a sentence\n").find("top level must be a map"), std::string::npos);
  std::filesystem::remove(p);
}

TEST(Config, RangesAreCheckedForGivenValuesAndDefaults) {
  auto c = Config::fromText("odometry:\n  voxel: -0.5\n  iterations: 1000000000\n", "r.yaml");
  const auto s = c.section("odometry");
  double voxel = 0.5;
  try {
    s.get("voxel", voxel, gcslam::config::Range::positive(10));
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("r.yaml: key 'odometry.voxel' (line 2): -0.5 is outside its range (0, 10]"),
              std::string::npos) << e.what();
  }
  int it = 4;
  EXPECT_THROW(s.get("iterations", it, {1, 100}), ConfigError);
  double absent = 3;
  EXPECT_NO_THROW(s.get("absent", absent, {0, 5}));
}

TEST(Config, NullKeysTagsAndAliasesAreRefused) {
  // Found by fuzz_config: a null key made MRPT throw a logic_error from a key lookup.
  for (const char* text : {"NULL: 1\n", "~: 1\n", "odometry:\n  null: 2\n", "a: !tag 1\n", "a: &x 1\nb: *x\n",
                           "a: !!map {b: 1}\n"}) {
    try {
      Config::fromText(text, "k.yaml");
      ADD_FAILURE() << text;
    } catch (const ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find("k.yaml:"), std::string::npos) << e.what();
    }
  }
}
