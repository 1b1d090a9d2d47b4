#pragma once
// The driver tests' input: `seconds` of the demo scenario's events of one kind.
#include <vector>

#include "gcslam/simulator/simulator.hpp"

namespace gcslam::testdata {

template <class T>
std::vector<T> simulated(double seconds, uint32_t seed) {
  auto p = sim::ScenarioParams::preset("demo");
  p.seed = seed;
  p.duration_s = seconds;
  sim::Simulator s(p);
  std::vector<T> out;
  while (auto e = s.next())
    if (auto* v = std::get_if<T>(&*e)) out.push_back(*v);
  return out;
}

}  // namespace gcslam::testdata
