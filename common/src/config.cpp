#include "gcslam/common/config.hpp"

#include <yaml.h>

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <iterator>
#include <limits>
#include <mutex>
#include <set>
#include <sstream>

#include "gcslam/common/log.hpp"

namespace gcslam::config {
namespace {

using node_t = mrpt::containers::yaml::node_t;

std::string scalarText(const node_t& n, const std::string& where) {
  if (!n.isScalar()) throw ConfigError(where + ": expected a value, found a " + n.typeName());
  try {
    return n.as<std::string>();
  } catch (const std::exception&) {
    throw ConfigError(where + ": value is not convertible to text");
  }
}

std::string lineOf(const node_t& n) {
  return n.marks.line > 0 || n.marks.column > 0 ? " (line " + std::to_string(n.marks.line + 1) + ")"
                                                : "";
}

template <class T>
T parseScalar(const node_t& n, const std::string& where);

template <>
bool parseScalar<bool>(const node_t& n, const std::string& where) {
  return parseBool(scalarText(n, where), where);
}
template <>
double parseScalar<double>(const node_t& n, const std::string& where) {
  return parseDouble(scalarText(n, where), where);
}
template <>
float parseScalar<float>(const node_t& n, const std::string& where) {
  const double d = parseDouble(scalarText(n, where), where);
  if (std::abs(d) > std::numeric_limits<float>::max())
    throw ConfigError(where + ": value out of range");
  return static_cast<float>(d);
}
template <>
int64_t parseScalar<int64_t>(const node_t& n, const std::string& where) {
  return parseInt(scalarText(n, where), where);
}
template <>
int parseScalar<int>(const node_t& n, const std::string& where) {
  const int64_t v = parseInt(scalarText(n, where), where);
  if (v < std::numeric_limits<int>::min() || v > std::numeric_limits<int>::max())
    throw ConfigError(where + ": integer out of range");
  return static_cast<int>(v);
}
template <>
std::string parseScalar<std::string>(const node_t& n, const std::string& where) {
  return scalarText(n, where);
}

template <class E>
std::vector<E> parseSequence(const node_t& n, const std::string& where) {
  if (!n.isSequence()) throw ConfigError(where + ": expected a list [a, b, ...], found a " +
                                         n.typeName());
  std::vector<E> out;
  size_t i = 0;
  for (const auto& e : n.asSequence())
    out.push_back(parseScalar<E>(e, where + "[" + std::to_string(i++) + "]"));
  return out;
}

template <class T>
std::string show(const T& v) {
  std::ostringstream ss;
  ss << v;
  return ss.str();
}
std::string show(bool v) { return v ? "true" : "false"; }
template <class E>
std::string show(const std::vector<E>& v) {
  std::string s = "[";
  for (size_t i = 0; i < v.size(); ++i) s += (i ? ", " : "") + show(v[i]);
  return s + "]";
}

template <class T>
T parseAny(const node_t& n, const std::string& where) {
  if constexpr (std::is_same_v<T, std::vector<double>>) {
    return parseSequence<double>(n, where);
  } else if constexpr (std::is_same_v<T, std::vector<std::string>>) {
    return parseSequence<std::string>(n, where);
  } else {
    return parseScalar<T>(n, where);
  }
}

/// The whole text through libyaml, the reference YAML parser, before MRPT's reader (which
/// prints a parse error and keeps the keys before it): any syntax error (a tab in the
/// indentation, an unclosed bracket, a control character), a duplicate key, an empty file or a
/// top level that is not a map is a ConfigError naming the file, line and column.
/// The structural rules of a config over libyaml's event stream: one document whose top level
/// is a map; no tags, aliases, empty or null keys, collections as keys, or duplicate keys.
class StrictYamlRules {
 public:
  explicit StrictYamlRules(const std::string& source) : source_(source) {}

  std::string at(const yaml_mark_t& m) const {
    return source_ + ":" + std::to_string(m.line + 1) + ":" + std::to_string(m.column + 1);
  }

  /// Throws ConfigError at the first event that breaks a rule.
  void onEvent(const yaml_event_t& ev) {
    const yaml_event_type_t type = ev.type;
    if (type == YAML_DOCUMENT_START_EVENT && ++documents_ > 1)
      throw ConfigError(at(ev.start_mark) + ": a second YAML document: a config is one document");
    noteTopLevel(ev);
    switch (type) {
      case YAML_SCALAR_EVENT: onScalar(ev); break;
      case YAML_ALIAS_EVENT:
        throw ConfigError(at(ev.start_mark) + ": a YAML alias (*name): configs write every value out");
      case YAML_MAPPING_START_EVENT:
        onCollectionStart(ev, ev.data.mapping_start.tag != nullptr, Collection::Mapping);
        break;
      case YAML_SEQUENCE_START_EVENT:
        onCollectionStart(ev, ev.data.sequence_start.tag != nullptr, Collection::Sequence);
        break;
      case YAML_MAPPING_END_EVENT:
      case YAML_SEQUENCE_END_EVENT:
        stack_.pop_back();
        valueDone();
        break;
      default: break;
    }
  }

  /// After the stream's end: refuses an empty config and a top level that is not a map.
  void finish() const {
    if (!top_seen_)
      throw ConfigError(source_ + ": the config is empty (no keys at all). Nothing was run: give a config "
                        "with at least `modules:` (configs/ has one per platform)");
    if (!top_is_map_)
      throw ConfigError(source_ + ": the top level must be a map of sections (modules:, channels:, odometry:, ...)");
  }

 private:
  /// One per open collection: for a mapping, the keys seen and whether a key is next.
  enum class Collection { Mapping, Sequence };
  struct Frame {
    bool mapping;
    bool expect_key = true;
    std::set<std::string> keys;
  };

  bool keyExpected() const { return !stack_.empty() && stack_.back().mapping && stack_.back().expect_key; }
  void valueDone() {
    if (!stack_.empty() && stack_.back().mapping) stack_.back().expect_key = !stack_.back().expect_key;
  }

  void noteTopLevel(const yaml_event_t& ev) {
    const yaml_event_type_t type = ev.type;
    const bool starts_node = type == YAML_SCALAR_EVENT || type == YAML_MAPPING_START_EVENT ||
                             type == YAML_SEQUENCE_START_EVENT || type == YAML_ALIAS_EVENT;
    if (!starts_node || !stack_.empty() || top_seen_) return;
    top_seen_ = true;
    top_is_map_ = type == YAML_MAPPING_START_EVENT;
    if (type == YAML_SCALAR_EVENT && ev.data.scalar.length == 0 && ev.data.scalar.plain_implicit) top_seen_ = false;
  }

  void onScalar(const yaml_event_t& ev) {
    if (ev.data.scalar.tag)
      throw ConfigError(at(ev.start_mark) + ": a YAML tag ('" + reinterpret_cast<const char*>(ev.data.scalar.tag) +
                        "'): configs hold plain values only");
    if (keyExpected()) {
      const std::string key(reinterpret_cast<const char*>(ev.data.scalar.value), ev.data.scalar.length);
      if (key.empty() || (ev.data.scalar.plain_implicit && (key == "~" || key == "null" || key == "Null" || key == "NULL")))
        throw ConfigError(at(ev.start_mark) + ": an empty or null key: every key is a name");
      if (!stack_.back().keys.insert(key).second)
        throw ConfigError(at(ev.start_mark) + ": duplicate key '" + key +
                          "' (the same map names it twice: which value is meant?)");
    }
    valueDone();
  }

  void onCollectionStart(const yaml_event_t& ev, bool tagged, Collection kind) {
    const bool mapping = kind == Collection::Mapping;
    if (tagged) throw ConfigError(at(ev.start_mark) + ": a YAML tag: configs hold plain values only");
    if (keyExpected()) throw ConfigError(at(ev.start_mark) + (mapping ? ": a map used as a key" : ": a list used as a key"));
    stack_.push_back(Frame{mapping, /*expect_key=*/true, {}});
  }

  const std::string& source_;
  std::vector<Frame> stack_;
  int documents_ = 0;
  bool top_is_map_ = false, top_seen_ = false;
};

void checkStrictYaml(const std::string& text, const std::string& source) {
  if (text.find('\0') != std::string::npos)
    throw ConfigError(source + ": not a YAML text (it holds NUL bytes: a binary file?)");
  yaml_parser_t parser;
  if (!yaml_parser_initialize(&parser)) throw ConfigError(source + ": cannot start the YAML parser");
  struct Closer {
    yaml_parser_t* p;
    ~Closer() { yaml_parser_delete(p); }
  } closer{&parser};
  yaml_parser_set_input_string(&parser, reinterpret_cast<const unsigned char*>(text.data()), text.size());
  StrictYamlRules rules(source);
  while (true) {
    yaml_event_t ev;
    if (!yaml_parser_parse(&parser, &ev)) {
      const std::string what = parser.problem ? parser.problem : "syntax error";
      const std::string ctx = parser.context ? std::string(" (") + parser.context + ")" : "";
      throw ConfigError(rules.at(parser.problem_mark) + ": YAML syntax error: " + what + ctx +
                        ". Nothing was run: fix the file (tabs are not allowed for indentation)");
    }
    struct EventFree {
      yaml_event_t* e;
      ~EventFree() { yaml_event_delete(e); }
    } free_event{&ev};
    if (ev.type == YAML_STREAM_END_EVENT) break;
    rules.onEvent(ev);
  }
  rules.finish();
}

}  // namespace

bool parseBool(const std::string& text, const std::string& where) {
  if (text == "true" || text == "True" || text == "TRUE") return true;
  if (text == "false" || text == "False" || text == "FALSE") return false;
  throw ConfigError(where + ": expected true or false, got '" + text + "'");
}

double parseDouble(const std::string& text, const std::string& where) {
  errno = 0;
  char* end = nullptr;
  const double d = std::strtod(text.c_str(), &end);
  if (text.empty() || end != text.c_str() + text.size() || errno == ERANGE || !std::isfinite(d))
    throw ConfigError(where + ": expected a number, got '" + text + "'");
  return d;
}

int64_t parseInt(const std::string& text, const std::string& where) {
  errno = 0;
  char* end = nullptr;
  const long long v = std::strtoll(text.c_str(), &end, 10);
  if (text.empty() || end != text.c_str() + text.size() || errno == ERANGE)
    throw ConfigError(where + ": expected an integer, got '" + text + "'");
  return v;
}

Config::Config() : root_(mrpt::containers::yaml::Map()), source_("<defaults>") {}

Config Config::fromFile(const std::filesystem::path& path) {
  if (!std::filesystem::exists(path))
    throw ConfigError("config file " + path.string() + " does not exist");
  if (std::filesystem::is_directory(path))
    throw ConfigError("config file " + path.string() + " is a directory");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw ConfigError("cannot read config file " + path.string());
  const std::string text((std::istreambuf_iterator<char>(in)), {});
  checkStrictYaml(text, path.string());
  Config c;
  c.source_ = path.string();
  try {
    c.root_ = mrpt::containers::yaml::FromText(text);
  } catch (const std::exception& e) {
    throw ConfigError(path.string() + ": YAML parse error: " + log::conciseMrptError(e.what()));
  }
  if (c.root_.isNullNode()) c.root_ = mrpt::containers::yaml::Map();
  if (!c.root_.isMap()) throw ConfigError(path.string() + ": top level must be a map of sections");
  return c;
}

Config Config::fromText(const std::string& text, const std::string& source_name) {
  checkStrictYaml(text, source_name);
  Config c;
  c.source_ = source_name;
  try {
    c.root_ = mrpt::containers::yaml::FromText(text);
  } catch (const std::exception& e) {
    throw ConfigError(source_name + ": YAML parse error: " + log::conciseMrptError(e.what()));
  }
  if (c.root_.isNullNode()) c.root_ = mrpt::containers::yaml::Map();
  if (!c.root_.isMap()) throw ConfigError(source_name + ": top level must be a map of sections");
  return c;
}

void Config::applyOverride(const std::string& key_equals_value) {
  const auto eq = key_equals_value.find('=');
  if (eq == std::string::npos || eq == 0)
    throw ConfigError("--set '" + key_equals_value + "': expected key=value, e.g. odometry.voxel_size=0.5");
  const std::string key = key_equals_value.substr(0, eq), value = key_equals_value.substr(eq + 1);
  std::vector<std::string> parts;
  std::stringstream ss(key);
  for (std::string p; std::getline(ss, p, '.');) {
    if (p.empty()) throw ConfigError("--set '" + key_equals_value + "': empty key component");
    parts.push_back(p);
  }
  node_t* n = &root_.node();
  for (size_t i = 0; i + 1 < parts.size(); ++i) {
    auto& m = n->asMap();
    auto it = m.find(node_t(parts[i]));
    if (it == m.end()) it = m.emplace(node_t(parts[i]), mrpt::containers::yaml::Map()).first;
    if (!it->second.isMap())
      throw ConfigError("--set '" + key_equals_value + "': '" + parts[i] + "' is a value, not a section");
    n = &it->second;
  }
  node_t v;
  if (!value.empty() && value.front() == '[') {
    try {
      v = mrpt::containers::yaml::FromText("v: " + value)["v"].node();
    } catch (const std::exception& e) {
      throw ConfigError("--set '" + key_equals_value + "': cannot parse list: " + e.what());
    }
  } else {
    v = node_t(value);
  }
  n->asMap()[node_t(parts.back())] = v;
}

Section Config::section(const std::string& name) const {
  const auto& m = root_.asMap();
  auto it = m.find(node_t(name));
  const node_t* n = nullptr;
  if (it != m.end()) {
    if (it->second.isNullNode()) {
      n = nullptr;
    } else if (!it->second.isMap()) {
      throw ConfigError(source_ + ": section '" + name + "'" + lineOf(it->second) +
                        " must be a map of key: value");
    } else {
      n = &it->second;
    }
  }
  return Section(n, name, source_);
}

bool Config::has(const std::string& name) const {
  return root_.asMap().count(node_t(name)) > 0;
}

std::vector<std::string> Config::topLevelKeys() const {
  std::vector<std::string> keys;
  for (const auto& kv : root_.asMap()) {
    if (!kv.first.isScalar()) throw ConfigError(source_ + ": a top-level key that is not a name");
    try {
      keys.emplace_back(kv.first.internalAsStr());
    } catch (const std::exception&) {
      throw ConfigError(source_ + ": a top-level key that is not a name" + lineOf(kv.second));
    }
  }
  return keys;
}

void Config::checkTopLevelKeys(const std::set<std::string>& known) const {
  for (const auto& k : topLevelKeys()) {
    if (known.count(k)) continue;
    std::string list;
    for (const auto& s : known) list += (list.empty() ? "" : ", ") + s;
    throw ConfigError(source_ + ": unknown section '" + k + "' (known: " + list + ")");
  }
}

namespace {
// MRPT writes an empty block sequence as a bare "key:", which its parser then rejects: write
// every sequence in flow style ("[]", "[1, 2, 3]") instead. (Empty maps: emptyMapsAsBraces.)
void flowSequences(node_t& n) {
  if (n.isSequence()) {
    n.printInShortFormat = true;
    for (auto& e : n.asSequence()) flowSequences(e);
  } else if (n.isMap()) {
    for (auto& kv : n.asMap()) flowSequences(kv.second);
  }
}

/// MRPT writes an empty map as a bare "key:" too, with no flow form: such a line, whose next
/// line that is not a comment is not indented deeper, becomes "key: {}".
std::string emptyMapsAsBraces(const std::string& text) {
  std::vector<std::string> lines;
  std::istringstream in(text);
  for (std::string l; std::getline(in, l);) lines.push_back(l);
  auto indent = [](const std::string& l) { return l.find_first_not_of(' '); };
  auto isComment = [&](const std::string& l) {
    const size_t i = indent(l);
    return i == std::string::npos || l[i] == '#';
  };
  std::string out;
  for (size_t i = 0; i < lines.size(); ++i) {
    std::string l = lines[i];
    const size_t last = l.find_last_not_of(' ');
    if (!isComment(l) && last != std::string::npos && l[last] == ':') {
      size_t j = i + 1;
      while (j < lines.size() && isComment(lines[j])) ++j;
      if (j == lines.size() || indent(lines[j]) <= indent(l)) l = l.substr(0, last + 1) + " {}";
    }
    out += l + "\n";
  }
  return out;
}

}  // namespace

std::string Config::sectionYaml(const std::string& name) const {
  mrpt::containers::yaml copy = root_;
  auto& m = copy.asMap();
  for (auto it = m.begin(); it != m.end();) it = it->first.as<std::string>() == name ? std::next(it) : m.erase(it);
  flowSequences(copy.node());
  std::ostringstream ss;
  copy.printAsYAML(ss);
  return emptyMapsAsBraces(ss.str());
}

std::string Config::toYaml() const {
  mrpt::containers::yaml copy = root_;
  flowSequences(copy.node());
  std::ostringstream ss;
  copy.printAsYAML(ss);
  return emptyMapsAsBraces(ss.str());
}

Section::Section(const node_t* node, std::string path, std::string source)
    : node_(node),
      path_(std::move(path)),
      source_(std::move(source)),
      used_(std::make_shared<std::set<std::string>>()),
      effective_(std::make_shared<std::vector<std::string>>()) {}

const node_t* Section::child(const std::string& key) const {
  if (!node_) return nullptr;
  const auto& m = node_->asMap();
  auto it = m.find(node_t(key));
  if (it == m.end()) return nullptr;
  return &it->second;
}

std::string Section::where(const std::string& key) const {
  const node_t* c = child(key);
  return source_ + ": key '" + path_ + "." + key + "'" + (c ? lineOf(*c) : "");
}

bool Section::has(const std::string& key) const { return child(key) != nullptr; }

template <class T>
const Section& Section::get(const std::string& key, T& value) const {
  used_->insert(key);
  if (const node_t* c = child(key); c && !c->isNullNode()) value = parseAny<T>(*c, where(key));
  effective_->push_back(path_ + "." + key + " = " + show(value));
  return *this;
}

std::string Range::text() const {
  auto num = [](double v) {
    if (v == std::floor(v) && std::abs(v) < 1e15) return std::to_string(static_cast<long long>(v));
    std::ostringstream ss;
    ss << v;
    return ss.str();
  };
  return std::string(lo_open ? "(" : "[") + num(lo) + ", " + num(hi) + (hi_open ? ")" : "]");
}

namespace {
std::mutex g_ranges_mutex;
std::map<std::string, std::string>& rangeRegistry() {
  static std::map<std::string, std::string> ranges;
  return ranges;
}
}  // namespace

std::map<std::string, std::string> declaredRanges() {
  std::lock_guard<std::mutex> lock(g_ranges_mutex);
  return rangeRegistry();
}

template <class T>
const Section& Section::get(const std::string& key, T& value, const Range& range) const {
  {
    std::lock_guard<std::mutex> lock(g_ranges_mutex);
    rangeRegistry()[path_ + "." + key] = range.text();
  }
  get(key, value);
  if (!range.contains(static_cast<double>(value))) {
    const std::string shown = show(value);
    throw ConfigError(where(key) + ": " + shown + " is outside its range " + range.text() +
                      (has(key) ? "" : " (the default: a code error)"));
  }
  return *this;
}

template <class T>
const Section& Section::require(const std::string& key, T& value) const {
  if (!has(key)) throw ConfigError(source_ + ": required key '" + path_ + "." + key + "' missing");
  return get(key, value);
}

Section Section::sub(const std::string& key) const {
  used_->insert(key);
  const node_t* c = child(key);
  if (c && !c->isNullNode() && !c->isMap())
    throw ConfigError(where(key) + ": expected a map of key: value");
  return Section(c && c->isMap() ? c : nullptr, path_ + "." + key, source_);
}

void Section::checkNoUnknownKeys() const {
  if (!node_) return;
  for (const auto& kv : node_->asMap()) {
    std::string k;
    try {
      k = kv.first.internalAsStr();
    } catch (const std::exception&) {
      throw ConfigError(source_ + ": a key of '" + path_ + "' that is not a name" + lineOf(kv.second));
    }
    if (used_->count(k)) continue;
    std::string known;
    for (const auto& s : *used_) known += (known.empty() ? "" : ", ") + s;
    throw ConfigError(source_ + ": unknown key '" + path_ + "." + k + "'" + lineOf(kv.second) +
                      " (known: " + known + ")");
  }
}

#define GCSLAM_INSTANTIATE(T)                                                  \
  template const Section& Section::get<T>(const std::string&, T&) const;     \
  template const Section& Section::require<T>(const std::string&, T&) const;
#define GCSLAM_INSTANTIATE_RANGED(T) \
  template const Section& Section::get<T>(const std::string&, T&, const Range&) const;
GCSLAM_INSTANTIATE_RANGED(int)
GCSLAM_INSTANTIATE_RANGED(int64_t)
GCSLAM_INSTANTIATE_RANGED(double)
GCSLAM_INSTANTIATE_RANGED(float)
#undef GCSLAM_INSTANTIATE_RANGED
GCSLAM_INSTANTIATE(bool)
GCSLAM_INSTANTIATE(int)
GCSLAM_INSTANTIATE(int64_t)
GCSLAM_INSTANTIATE(double)
GCSLAM_INSTANTIATE(float)
GCSLAM_INSTANTIATE(std::string)
GCSLAM_INSTANTIATE(std::vector<double>)
GCSLAM_INSTANTIATE(std::vector<std::string>)
#undef GCSLAM_INSTANTIATE

}  // namespace gcslam::config
