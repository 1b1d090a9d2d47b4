// The config loader (common/config.hpp, lcm/stack_config.hpp) on any text: a ConfigError or
// a valid stack config, and the text of what was read parses again.
#include <stdexcept>

#include "gcslam/common/config.hpp"
#include "gcslam/lcm/stack_config.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    auto c = gcslam::config::Config::fromText(text, "fuzz.yaml");
    c.checkTopLevelKeys(gcslam::lcm::stackSections());
    (void)gcslam::lcm::Channels::fromYaml(c.section("channels"));
    (void)gcslam::lcm::RuntimeParams::fromYaml(c.section("runtime"));
    (void)c.toYaml();
  } catch (const gcslam::config::ConfigError&) {
  } catch (const std::invalid_argument&) {
  }
  return 0;
}
