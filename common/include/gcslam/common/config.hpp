#pragma once
// YAML configuration (mrpt::containers::yaml) with strict, typed reading: an unknown or mistyped
// key is an error naming the file and the key, never a silently kept default.
//
//   struct Params {
//     double voxel_size = 0.5;  ///< [m]
//     static Params fromYaml(const config::Section& s) {
//       Params p;
//       s.get("voxel_size", p.voxel_size);
//       s.checkNoUnknownKeys();
//       return p;
//     }
//   };
#include <mrpt/containers/yaml.h>

#include <cmath>
#include <filesystem>
#include <map>
#include <memory>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

namespace gcslam::config {

/// Thrown for every configuration problem; what() names the source and the key.
struct ConfigError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

class Section;

/// The documented range of a numeric parameter: [lo, hi], either end open. A value outside it
/// (or not finite) is a ConfigError naming the file, line, key and the range.
struct Range {
  double lo, hi;
  bool lo_open = false, hi_open = false;
  /// (0, hi]
  static Range positive(double hi) { return {0, hi, /*lo_open=*/true, /*hi_open=*/false}; }
  bool contains(double v) const {
    return std::isfinite(v) && (lo_open ? v > lo : v >= lo) && (hi_open ? v < hi : v <= hi);
  }
  std::string text() const;
};

class Config {
 public:
  Config();
  /// Parses a YAML file. Throws ConfigError naming the file.
  static Config fromFile(const std::filesystem::path& path);
  static Config fromText(const std::string& text, const std::string& source_name);

  /// Applies "a.b.c=value" (value parsed as YAML: scalars, or [x, y] lists).
  void applyOverride(const std::string& key_equals_value);

  /// Reader of a top-level section (empty if absent, so every key keeps its default).
  Section section(const std::string& name) const;
  bool has(const std::string& name) const;
  /// Top-level keys present in the file.
  std::vector<std::string> topLevelKeys() const;
  /// Throws ConfigError if a top-level key is not in `known`.
  void checkTopLevelKeys(const std::set<std::string>& known) const;

  /// The configuration in effect, as YAML text.
  std::string toYaml() const;
  /// One top-level section as YAML text ("" without it): what a module's checkpoint is tied to.
  std::string sectionYaml(const std::string& name) const;
  const std::string& source() const { return source_; }
  mrpt::containers::yaml& root() { return root_; }
  const mrpt::containers::yaml& root() const { return root_; }

 private:
  mrpt::containers::yaml root_;
  std::string source_;
};

/// Strict reader of one map node. Records which keys were read and the values in effect.
class Section {
 public:
  Section(const mrpt::containers::yaml::node_t* node, std::string path, std::string source);

  /// Reads `key` into `value` if present; keeps `value` (the default) if absent. Throws
  /// ConfigError if present with the wrong type. Supported: bool, int, int64_t, double, float,
  /// std::string, std::vector<double>, std::vector<std::string>.
  template <class T>
  const Section& get(const std::string& key, T& value) const;

  /// get() and a range check of the value in effect (the default included).
  template <class T>
  const Section& get(const std::string& key, T& value, const Range& range) const;

  /// Like get() but the key must be present.
  template <class T>
  const Section& require(const std::string& key, T& value) const;

  /// A nested map (empty reader if absent). Marks `key` as used.
  Section sub(const std::string& key) const;
  bool has(const std::string& key) const;

  /// Throws ConfigError listing keys present but never read.
  void checkNoUnknownKeys() const;
  /// "key = value" for every key read, with the value in effect (defaults included).
  const std::vector<std::string>& effective() const { return *effective_; }
  const std::string& path() const { return path_; }

 private:
  const mrpt::containers::yaml::node_t* child(const std::string& key) const;
  std::string where(const std::string& key) const;

  const mrpt::containers::yaml::node_t* node_;  ///< map node or nullptr
  std::string path_, source_;
  std::shared_ptr<std::set<std::string>> used_;
  std::shared_ptr<std::vector<std::string>> effective_;
};

/// Every range declared so far by Section::get(key, value, Range), by full key
/// ("odometry.registration.outer_iterations" -> "[1, 100]"): the one place a parameter's range
/// is written, which the README key tables are checked against (a test).
std::map<std::string, std::string> declaredRanges();

/// Parses a whole scalar text strictly; throw ConfigError with `where` on failure.
bool parseBool(const std::string& text, const std::string& where);
double parseDouble(const std::string& text, const std::string& where);
int64_t parseInt(const std::string& text, const std::string& where);

}  // namespace gcslam::config
