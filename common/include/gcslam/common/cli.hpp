#pragma once
// The exit-code contract of every executable (gcslam, the modules, the drivers, the player and the
// tools): 0 success (and --help), 1 a failure with nothing usable (a bad argument, config or
// file), 3 partial (kExitPartial, validate.hpp: a damaged input's good part was written), 4 a module
// that refuses to go on with what it was given (kExitRefused: a checkpoint of another session or
// config, damaged, or a gap after a restart longer than it can bridge; gcslam launch does not
// restart it). CLI11's
// own codes (105 for a value out of range, 106 for a missing one, ...) become 1, its message kept.
// Header-only: the executables that include it link CLI11.
#include <CLI/CLI.hpp>

#include <optional>

namespace gcslam::cli {

constexpr int kExitFailure = 1;
constexpr int kExitRefused = 4;

/// Parses the command line. Returns the code main must exit with now (0 after --help, 1 after
/// a bad argument, CLI11's message printed), or nothing when the program goes on:
/// `if (const auto code = cli::parse(app, argc, argv)) return *code;`
inline std::optional<int> parse(CLI::App& app, int argc, char** argv) {
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : kExitFailure;
  }
  return std::nullopt;
}

}  // namespace gcslam::cli
