// RESULTS.md and results.json from the collected figures.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <sstream>

#include "gcslam/eval/significance.hpp"
#include "results.hpp"

namespace gcslam::bench {
namespace {

using Getter = std::function<double(const Cell&)>;

/// The paper's line beyond which a map is unusable for navigation [m].
constexpr double kWarpLimitM = 2.0;

double trajValue(const Cell& c, double TrajectoryFigures::*field) {
  return c.traj ? c.traj.value().*field : std::nan("");
}
Getter traj(double TrajectoryFigures::*field) {
  return [field](const Cell& c) { return trajValue(c, field); };
}
Getter absTraj(double TrajectoryFigures::*field) {
  return [field](const Cell& c) { return std::fabs(trajValue(c, field)); };
}
Getter costValue(double RunCost::*field) {
  return [field](const Cell& c) { return c.cost ? c.cost.value().*field : std::nan(""); };
}

std::vector<double> valuesOf(const std::vector<Cell>& cells, const Getter& get) {
  std::vector<double> v;
  for (const auto& c : cells) v.push_back(get(c));
  return v;
}

std::string num(double x, int decimals = 3) {
  if (!std::isfinite(x)) return "-";
  char b[64];
  std::snprintf(b, sizeof b, "%.*f", decimals, x);
  return b;
}

/// "mean ± sd (n)" over the seeds that have the figure, or "-".
std::string meanCell(const std::vector<Cell>& cells, const Getter& get, int decimals = 3) {
  const auto v = valuesOf(cells, get);
  int n = 0;
  for (double x : v) n += std::isfinite(x);
  if (n == 0) return "-";
  const auto [mean, sd] = meanAndSpread(v);
  if (n == 1) return num(mean, decimals);
  return num(mean, decimals) + " ± " + num(sd, decimals);
}

const Scenario* find(const std::vector<Scenario>& list, const std::string& id) {
  for (const auto& s : list)
    if (s.id == id) return &s;
  return nullptr;
}

std::string seedsText(const Scenario& s) {
  std::string t;
  for (int seed : s.seeds) t += (t.empty() ? "" : ", ") + std::to_string(seed);
  return t;
}

std::string commandOf(const Results& r, const std::string& experiment) {
  for (const auto& e : r.experiments)
    if (e.name.rfind(experiment, 0) == 0) return e.command;
  return "";
}

void notes(std::ostream& os, const std::vector<std::string>& lines) {
  for (const auto& l : lines) os << l << "\n";
  os << "\n";
}

void missingRows(std::ostream& os, const Scenario& s) {
  bool any = false;
  for (const auto& v : variants()) {
    const auto& cells = s.cells.at(v.id);
    for (size_t i = 0; i < cells.size(); ++i) {
      if (cells[i].missing.empty()) continue;
      if (!any) os << "Missing figures:\n";
      any = true;
      os << "- " << s.label << ", " << v.label;
      if (s.seeds.size() > 1 || s.seeds[i] != 0) os << ", seed " << s.seeds[i];
      os << ": " << cells[i].missing << "\n";
    }
  }
  if (any) os << "\n";
}

void parkTable(std::ostream& os, const Results& r) {
  const Scenario* s = find(r.scenarios, "park");
  os << "## 1. Park: warping along gravity\n\n";
  if (!s) return void(os << "Not run.\n\n");
  os << "Start-to-end height error (the estimate's end-minus-start height minus the truth's; the route is a "
        "closed loop) and the worst height error along the route, both aligned at the first position and yaw; "
        "mean ± standard deviation over seeds "
     << seedsText(*s) << ". The paper's line: a map whose start and end differ by more than " << num(kWarpLimitM, 0)
     << " m in height is unusable for navigation.\n\n";
  os << "| configuration | start-to-end [m] | abs(start-to-end) [m] | worst on the way [m] | seeds beyond 2 m | ATE "
        "RMSE [m] |\n"
        "|---|---|---|---|---|---|\n";
  for (const auto& v : variants()) {
    const auto& cells = s->cells.at(v.id);
    int beyond = 0, n = 0;
    for (double x : valuesOf(cells, absTraj(&TrajectoryFigures::start_end_height_err_m)))
      if (std::isfinite(x)) ++n, beyond += x > kWarpLimitM;
    os << "| " << v.label << " | " << meanCell(cells, traj(&TrajectoryFigures::start_end_height_err_m)) << " | "
       << meanCell(cells, absTraj(&TrajectoryFigures::start_end_height_err_m)) << " | "
       << meanCell(cells, traj(&TrajectoryFigures::worst_height_err_m)) << " | " << beyond << " of " << n << " | "
       << meanCell(cells, traj(&TrajectoryFigures::ate_rmse_m)) << " |\n";
  }
  if (r.peers.count("park_seed1")) {
    const Cell& p = r.peers.at("park_seed1");
    os << "| peer: KISS-ICP (seed 1 only, run elsewhere, evaluated here; heights aligned at its whole first pose) | "
       << meanCell({p}, traj(&TrajectoryFigures::start_end_height_err_m)) << " | "
       << meanCell({p}, absTraj(&TrajectoryFigures::start_end_height_err_m)) << " | "
       << meanCell({p}, traj(&TrajectoryFigures::worst_height_err_m)) << " | "
       << (p.traj && std::fabs(p.traj->start_end_height_err_m) > kWarpLimitM ? "1 of 1"
           : p.traj                                                          ? "0 of 1"
                                                                             : "-")
       << " | " << meanCell({p}, traj(&TrajectoryFigures::ate_rmse_m)) << " |\n";
  }
  os << "\n";
  notes(os, {"Command: the front-end recorded once per seed, every back-end configuration replayed from it "
             "(a replayed back-end gives the trajectory of the whole stack run at once):",
             "`" + commandOf(r, "park") + "`"});
  missingRows(os, *s);
}

void farmTable(std::ostream& os, const Results& r) {
  const Scenario* s = find(r.scenarios, "farm");
  os << "## 2. Farm: accuracy against the RTK truth, and cost\n\n";
  if (!s) return void(os << "Not run.\n\n");
  os << "ATE after an SE(3) fit, mean ± standard deviation over seeds " << seedsText(*s)
     << ". CPU and memory: the odometry row is the front-end run (recording its output), every other row the "
        "back-end replayed from that recording, so its CPU % and peak RSS are the back-end's (the whole stack "
        "at once is in table 6).\n\n";
  os << "| configuration | ATE max [m] | ATE min [m] | ATE RMSE [m] | CPU [%] | peak RSS [MiB] |\n"
        "|---|---|---|---|---|---|\n";
  for (const auto& v : variants()) {
    const auto& cells = s->cells.at(v.id);
    os << "| " << v.label << " | " << meanCell(cells, traj(&TrajectoryFigures::ate_max_m)) << " | "
       << meanCell(cells, traj(&TrajectoryFigures::ate_min_m), 4) << " | "
       << meanCell(cells, traj(&TrajectoryFigures::ate_rmse_m), 4) << " | "
       << meanCell(cells, costValue(&RunCost::cpu_percent), 0) << " | "
       << meanCell(cells, costValue(&RunCost::peak_rss_mib), 0) << " |\n";
  }
  os << "\n";
  notes(os, {"Command: `" + commandOf(r, "farm") + "`"});
  missingRows(os, *s);
}

void accuracyRow(std::ostream& os, const std::string& label, const std::vector<Cell>& cells) {
  os << "| " << label << " | " << meanCell(cells, traj(&TrajectoryFigures::ate_rmse_m), 4) << " | "
     << meanCell(cells, traj(&TrajectoryFigures::t_rel_pct), 2) << " | "
     << meanCell(cells, traj(&TrajectoryFigures::r_rel_deg_per_100m), 3) << " | "
     << meanCell(cells, traj(&TrajectoryFigures::start_end_height_err_m)) << " |\n";
}

void urbanKittiTable(std::ostream& os, const Results& r) {
  os << "## 3. Urban and KITTI 0013: ATE, the KITTI metric, height at the end\n\n"
        "ATE after an SE(3) fit; t_rel [%] and r_rel [deg/100 m] as the KITTI devkit defines them (segments of "
        "100-800 m where the route is that long, shorter ones otherwise: see `gcslam eval`); the height error at "
        "the end aligned at the first position and yaw. KITTI without its 0.205 deg beam correction "
        "(`gcslam import kitti --vertical-correction-deg 0`) is the real-data case of a front-end that warps.\n\n";
  os << "| input | configuration | ATE RMSE [m] | t_rel [%] | r_rel [deg/100 m] | height at the end [m] |\n"
        "|---|---|---|---|---|---|\n";
  if (const Scenario* s = find(r.scenarios, "urban"))
    for (const auto& v : variants())
      accuracyRow(os, "urban (seeds " + seedsText(*s) + ") | " + v.label, s->cells.at(v.id));
  for (const auto& k : r.kitti) {
    for (const auto& v : variants()) accuracyRow(os, k.label + " | " + v.label, k.cells.at(v.id));
    const std::string peer = "kitti_" + k.id;
    if (r.peers.count(peer))
      accuracyRow(os,
                  k.label + " | peer: KISS-ICP (run elsewhere, evaluated here; height aligned at its whole first pose)",
                  {r.peers.at(peer)});
  }
  os << "\n";
  if (!r.kitti_absent.empty()) os << "KITTI rows: data absent (" << r.kitti_absent << ").\n\n";
  notes(os, {"Commands: `" + commandOf(r, "urban") + "`; `" + commandOf(r, "kitti") + "`"});
  if (const Scenario* s = find(r.scenarios, "urban")) missingRows(os, *s);
  for (const auto& k : r.kitti) missingRows(os, k);
  for (const auto& [id, c] : r.peers)
    if (!c.missing.empty()) os << "- peer " << id << ": " << c.missing << "\n";
}

struct Metric {
  std::string scenario, label;
  Getter get;
};

std::vector<Metric> significanceMetrics() {
  return {{"park", "abs(start-to-end height error)", absTraj(&TrajectoryFigures::start_end_height_err_m)},
          {"farm", "ATE RMSE", traj(&TrajectoryFigures::ate_rmse_m)},
          {"urban", "ATE RMSE", traj(&TrajectoryFigures::ate_rmse_m)}};
}

/// Paired differences over the seeds both have.
void pairedValues(const std::vector<Cell>& a, const std::vector<Cell>& b, const Getter& get, std::vector<double>& va,
                  std::vector<double>& vb) {
  for (size_t i = 0; i < a.size() && i < b.size(); ++i) {
    const double x = get(a[i]), y = get(b[i]);
    if (std::isfinite(x) && std::isfinite(y)) va.push_back(x), vb.push_back(y);
  }
}

}  // namespace

/// One ablation against the full system: the tests and effect sizes.
nlohmann::ordered_json significanceOf(const std::vector<Cell>& ablation, const std::vector<Cell>& full,
                                      const std::function<double(const Cell&)>& get) {
  std::vector<double> a, b;
  pairedValues(ablation, full, get, a, b);
  nlohmann::ordered_json j = {{"pairs", a.size()}};
  if (a.size() < 2) return j;
  std::vector<double> d;
  for (size_t i = 0; i < a.size(); ++i) d.push_back(a[i] - b[i]);
  const auto [mean, sd] = meanAndSpread(d);
  const auto w = eval::wilcoxonSignedRank(a, b);
  const auto t = eval::pairedTTest(a, b);
  const double total = w.n * (w.n + 1) / 2.0;
  j["mean_difference"] = mean;
  j["sd_difference"] = sd;
  // Cohen's d_z: the mean paired difference in units of its spread.
  j["cohens_dz"] = sd > 0 ? mean / sd : std::nan("");
  // Matched-pairs rank-biserial correlation: (W+ - W-) / (W+ + W-), from -1 to 1.
  j["rank_biserial"] = total > 0 ? (2 * w.statistic - total) / total : std::nan("");
  j["wilcoxon"] = {{"w_plus", w.statistic}, {"p", w.p_value}, {"n", w.n}, {"exact", w.exact}};
  j["t_test"] = {{"t", t.statistic}, {"p", t.p_value}, {"n", t.n}};
  return j;
}

namespace {

void significanceTable(std::ostream& os, const Results& r) {
  os << "## 4. Significance: each configuration against the full system\n\n"
        "Paired over seeds (the same seed, so the same world, route and sensor noise, for both). Difference = "
        "configuration minus full system (positive: the configuration is worse). Effect sizes: Cohen's d_z (mean "
        "difference over its standard deviation) and the matched-pairs rank-biserial correlation r (1: the "
        "configuration worse on every seed). With n seeds the exact two-sided Wilcoxon p cannot go below 2 / 2^n "
        "(0.0625 for 5 seeds), so the t test is the sharper of the two here, at the price of assuming normal "
        "differences.\n\n";
  os << "| scenario | metric | configuration | pairs | mean difference | d_z | r | Wilcoxon W+ (p) | t (p) |\n"
        "|---|---|---|---|---|---|---|---|---|\n";
  for (const auto& m : significanceMetrics()) {
    const Scenario* s = find(r.scenarios, m.scenario);
    if (!s) continue;
    for (const auto& v : variants()) {
      if (v.id == "full") continue;
      const auto j = significanceOf(s->cells.at(v.id), s->cells.at("full"), m.get);
      os << "| " << m.scenario << " | " << m.label << " | " << v.label << " | " << j["pairs"].get<size_t>() << " | ";
      if (!j.contains("wilcoxon")) {
        os << "- | - | - | - | - |\n";
        continue;
      }
      os << num(j["mean_difference"].get<double>(), 4) << " m | " << num(j["cohens_dz"].get<double>(), 2) << " | "
         << num(j["rank_biserial"].get<double>(), 2) << " | " << num(j["wilcoxon"]["w_plus"].get<double>(), 1) << " ("
         << num(j["wilcoxon"]["p"].get<double>(), 4) << ") | " << num(j["t_test"]["t"].get<double>(), 2) << " ("
         << num(j["t_test"]["p"].get<double>(), 4) << ") |\n";
    }
  }
  os << "\n`gcslam report --variant NAME=DIRS` gives the same tests for any set of run folders.\n\n";
}

void zRow(std::ostream& os, const std::string& label, const std::map<std::string, std::vector<Cell>>& cells) {
  os << "| " << label;
  for (const char* id : {"no_gravity", "full", "odometry", "gravity"}) {
    const auto& c = cells.at(id);
    os << " | " << meanCell(c, traj(&TrajectoryFigures::z_rmse_m)) << " / "
       << meanCell(c, traj(&TrajectoryFigures::start_end_height_err_m));
  }
  os << " |\n";
}

void zTable(std::ostream& os, const Results& r) {
  os << "## 5. Height (Z-axis) error with and without the gravity factor\n\n"
        "Each cell: z RMSE after an SE(3) fit / height error at the end aligned at the first position and yaw, "
        "[m], mean ± standard deviation over seeds. Two pairs: the full system without and with gravity, and the "
        "loop-free, GPS-free case (odometry alone against odometry + gravity), where nothing else levels the "
        "map.\n\n";
  os << "| scenario | full without gravity | full system | odometry alone | odometry + gravity |\n"
        "|---|---|---|---|---|\n";
  for (const auto& s : r.scenarios) zRow(os, s.label, s.cells);
  for (const auto& k : r.kitti) zRow(os, k.label, k.cells);
  os << "\n";
}

std::string msCell(const RunCost& c, const std::string& module) {
  const auto it = c.per_scan_ms.find(module);
  if (it == c.per_scan_ms.end()) return "-";
  return num(it->second.first, 1) + " / " + num(it->second.second, 1);
}

void costTable(std::ostream& os, const Results& r) {
  os << "## 6. Cost: the whole stack at once (`gcslam run`, every module)\n\n"
        "Per scan [ms], median / p99 (timing.csv: each module's handler time between one scan and the next; work "
        "a module's own threads do is in the CPU figure, not here); the back-end's share of the summed per-scan "
        "time (every module but the input and the odometry); CPU % of one core over the run (200 %: both cores); "
        "peak RSS; real-time factor (the data's duration over the wall time; above 1 is faster than the "
        "sensor).\n\n";
  os << "| scenario | input | odometry | gravity | scancontext | graph | mapping | total | back-end share | CPU [%] | "
        "peak RSS [MiB] | real-time factor |\n|---|---|---|---|---|---|---|---|---|---|---|---|\n";
  for (const auto& [id, cell] : r.cost) {
    os << "| " << id;
    if (!cell.cost) {
      os << " | " << cell.missing << " |||||||||||\n";
      continue;
    }
    const RunCost& c = *cell.cost;
    for (const char* m : {"input", "odometry", "gravity", "scancontext", "graph", "mapping", "total"})
      os << " | " << msCell(c, m);
    os << " | " << num(100 * c.backend_share, 1) << " % | " << num(c.cpu_percent, 0) << " | " << num(c.peak_rss_mib, 0)
       << " | " << num(c.realTimeFactor(), 2) << "x |\n";
  }
  os << "\n";
  notes(os, {"Command: `" + commandOf(r, "cost") + "`"});
}

/// "lo-hi UNIT" over the finite values (one value when they agree), or "-".
std::string rangeCell(const std::vector<double>& v, int decimals, const std::string& unit) {
  double lo = std::nan(""), hi = std::nan("");
  for (double x : v) {
    if (!std::isfinite(x)) continue;
    lo = std::isfinite(lo) ? std::min(lo, x) : x;
    hi = std::isfinite(hi) ? std::max(hi, x) : x;
  }
  if (!std::isfinite(lo)) return "-";
  const std::string a = num(lo, decimals), b = num(hi, decimals);
  return a == b ? a + unit : a + "-" + b + unit;
}

/// The sensor a scenario's loop verification works on (the verification-time targets are per sensor).
std::string sensorOf(const std::string& scenario) {
  if (scenario == "park") return "VLP-16";
  if (scenario == "farm") return "RS-16";
  if (scenario == "urban") return "HDL-64E";
  return "";
}

void loopsTable(std::ostream& os, const Results& r) {
  os << "## 7. Loop closure against the truth\n\n"
        "`bench_scancontext --eval RUN` on the run folders of the two configurations with loop closure: a revisit "
        "is a keyframe with an older one, outside the detector's exclusion window, within 5 m in truth; recall is "
        "the share of revisits that got a right loop; a loop is wrong when its T_from_to is more than 1 m or 2 deg "
        "from the truth. Verification time: the median per run of the wall time the node spent verifying a "
        "candidate (each run alone on the machine: scripts/bench runs one experiment at a time).\n\n";
  bool any = false;
  for (const auto& s : r.scenarios)
    for (const char* id : {"loops", "full"})
      for (const auto& c : s.cells.at(id)) any = any || c.loops.has_value();
  if (!any) return void(os << "Not run.\n\n");
  os << "| scenario | configuration | keyframes | revisits | verifications | loops (wrong) | precision | recall, per "
        "seed | recall, all seeds | worst loop error | verification median, per seed |\n"
        "|---|---|---|---|---|---|---|---|---|---|---|\n";
  for (const auto& s : r.scenarios)
    for (const std::string id : {"loops", "full"}) {
      int64_t keyframes = 0, revisits = 0, attempts = 0, accepted = 0, wrong = 0, recalled = 0, runs = 0;
      double worst_m = 0, worst_deg = 0;
      std::vector<double> recall, verify;
      for (const auto& c : s.cells.at(id)) {
        if (!c.loops) continue;
        const LoopFigures& l = *c.loops;
        ++runs;
        keyframes += l.keyframes, revisits += l.revisits, attempts += l.attempts;
        accepted += l.accepted, wrong += l.wrong;
        if (std::isfinite(l.recall_pct)) recalled += std::llround(l.recall_pct * l.revisits / 100);
        if (std::isfinite(l.worst_error_m)) worst_m = std::max(worst_m, l.worst_error_m);
        if (std::isfinite(l.worst_error_deg)) worst_deg = std::max(worst_deg, l.worst_error_deg);
        recall.push_back(l.recall_pct);
        verify.push_back(l.verify_median_ms);
      }
      if (runs == 0) continue;
      os << "| " << s.id << " (" << sensorOf(s.id) << ", " << runs << (runs == 1 ? " seed) | " : " seeds) | ")
         << (id == "loops" ? "odometry + loops (GPS off)" : "full system") << " | " << keyframes << " | " << revisits
         << " | " << attempts << " | " << accepted << " (" << wrong << ") | "
         << (accepted ? num(100.0 * (accepted - wrong) / accepted, 0) + " %" : "-") << " | "
         << rangeCell(recall, 0, " %") << " | "
         << (revisits ? num(100.0 * recalled / revisits, 0) + " % (" + std::to_string(recalled) + " of " +
                            std::to_string(revisits) + ")"
                      : "no revisits")
         << " | " << (accepted ? num(worst_m, 3) + " m, " + num(worst_deg, 2) + " deg" : "-") << " | "
         << rangeCell(verify, 1, " ms") << " |\n";
    }
  os << "\n";
}

/// The worst (largest) value of a figure over the seeds, NaN when none has it.
double worstOf(const std::vector<Cell>& cells, const Getter& get) {
  double worst = std::nan("");
  for (double x : valuesOf(cells, get))
    if (std::isfinite(x) && !(x <= worst)) worst = x;
  return worst;
}

void targetLine(std::ostream& os, const std::string& what, double value, const std::string& unit, double target,
                bool at_most, const std::string& source) {
  const int decimals = unit == " MiB" || unit == " %" ? 0 : unit == " ms" ? 1 : unit == "x" ? 2 : 3;
  os << "| " << what << " | " << (std::isfinite(value) ? num(value, decimals) + unit : "-") << " | "
     << (at_most ? "<= " : ">= ") << num(target, decimals) << unit << " (" << source << ") | ";
  if (!std::isfinite(value))
    os << "not measured |\n";
  else
    os << ((at_most ? value <= target : value >= target) ? "met" : "**missed**") << " |\n";
}

void targetsTable(std::ostream& os, const Results& r) {
  os << "## Against the targets of earlier issues\n\n"
        "The worst seed counts. The park's targets (height, memory, real-time factor) were set for the whole "
        "3.1 km loop, and KITTI's for the whole drive: a shorter route (--quick) meets the first two more "
        "easily. The loop targets are read on the odometry + loops configuration (GPS off), as issue 12 "
        "measured them; the park's only revisits are its closing metres.\n\n"
        "| target | measured | target | |\n|---|---|---|---|\n";
  if (const Scenario* s = find(r.scenarios, "park")) {
    targetLine(os, "park, odometry + gravity, no loops, no GPS: abs(start-to-end height error)",
               worstOf(s->cells.at("gravity"), absTraj(&TrajectoryFigures::start_end_height_err_m)), " m", 0.3, true,
               "issue 11");
    targetLine(os, "park, the same: worst height error on the way",
               worstOf(s->cells.at("gravity"), traj(&TrajectoryFigures::worst_height_err_m)), " m", 0.5, true,
               "issue 11");
  }
  // Loop closure (issues 12 and 28) on the loop detector without GPS, the worst seed.
  const auto worstLoops = [](const Scenario& s, double LoopFigures::*field, bool lowest) {
    double worst = std::nan("");
    for (const auto& c : s.cells.at("loops")) {
      const double x = c.loops ? c.loops.value().*field : std::nan("");
      if (std::isfinite(x) && !(lowest ? x >= worst : x <= worst)) worst = x;
    }
    return worst;
  };
  for (const std::string id : {"park", "urban"})
    if (const Scenario* s = find(r.scenarios, id)) {
      const std::string what = id + ", odometry + loops (GPS off): ";
      const bool vlp = id == "park";
      targetLine(os, what + "loop-closure recall, lowest seed", worstLoops(*s, &LoopFigures::recall_pct, true), " %",
                 80, false, "issue 12");
      targetLine(os, what + "loop precision, lowest seed", worstLoops(*s, &LoopFigures::precision_pct, true), " %", 100,
                 false, "issue 12");
      targetLine(os, what + sensorOf(id) + " verification median, slowest seed",
                 worstLoops(*s, &LoopFigures::verify_median_ms, false), " ms", vlp ? 50 : 70, true,
                 vlp ? "issue 12" : "issue 28");
    }
  if (const Scenario* s = find(r.scenarios, "farm"))
    targetLine(os, "farm, full system: ATE RMSE", worstOf(s->cells.at("full"), traj(&TrajectoryFigures::ate_rmse_m)),
               " m", 0.08, true, "issue 11");
  for (const auto& k : r.kitti)
    if (k.id == "corrected")
      targetLine(os, "KITTI 0013, odometry alone: ATE RMSE",
                 worstOf(k.cells.at("odometry"), traj(&TrajectoryFigures::ate_rmse_m)), " m", 0.25, true, "issue 5");
  const auto rtf = [&](const char* id) {
    return r.cost.count(id) && r.cost.at(id).cost ? r.cost.at(id).cost->realTimeFactor() : std::nan("");
  };
  targetLine(os, "KITTI 0013 from the drive folder, whole stack: real-time factor", rtf("kitti"), "x", 1.5, false,
             "issue 28");
  targetLine(os, "park streamed from sim:park, whole stack: real-time factor", rtf("park"), "x", 8, false, "issue 28");
  if (r.cost.count("park") && r.cost.at("park").cost)
    targetLine(os, "park, whole stack: peak RSS", r.cost.at("park").cost->peak_rss_mib, " MiB", 600, true, "issue 28");
  os << "\n";
}

void experimentsTable(std::ostream& os, const Results& r) {
  os << "## How this was made\n\n"
     << "Commit " << r.commit << "; " << r.machine << "; mode: " << r.mode << ".\n\n"
     << "| experiment | status | wall [s] | log |\n|---|---|---|---|\n";
  double total = 0;
  for (const auto& e : r.experiments) {
    total += e.seconds;
    os << "| " << e.name << " | " << e.status << " | " << num(e.seconds, 0) << " | `" << e.log << "` |\n";
  }
  os << "| all | | " << num(total, 0) << " | |\n\n";
}

}  // namespace

std::string resultsMarkdown(const Results& r, const std::vector<std::string>& plots) {
  std::ostringstream os;
  os << "# GC-SLAM results\n\nGenerated by `scripts/bench` (do not edit: run it again). Every figure below is in "
        "`results.json` with the commit it came from. docs/BENCHMARKS.md is the lab notebook these summarise.\n\n";
  parkTable(os, r);
  farmTable(os, r);
  urbanKittiTable(os, r);
  significanceTable(os, r);
  zTable(os, r);
  costTable(os, r);
  loopsTable(os, r);
  targetsTable(os, r);
  os << "## Plots\n\n";
  for (const auto& p : plots) os << "![" << p << "](" << p << ")\n\n";
  experimentsTable(os, r);
  return os.str();
}

}  // namespace gcslam::bench

namespace gcslam::bench {
namespace {

nlohmann::ordered_json trajJson(const TrajectoryFigures& f) {
  return {{"ate_rmse_m", f.ate_rmse_m},
          {"ate_max_m", f.ate_max_m},
          {"ate_min_m", f.ate_min_m},
          {"z_rmse_m", f.z_rmse_m},
          {"start_end_height_err_m", f.start_end_height_err_m},
          {"worst_height_err_m", f.worst_height_err_m},
          {"t_rel_pct", f.t_rel_pct},
          {"r_rel_deg_per_100m", f.r_rel_deg_per_100m},
          {"kitti_segments", f.kitti_segments},
          {"path_length_m", f.path_length_m},
          {"poses", f.poses}};
}

nlohmann::ordered_json costJson(const RunCost& c) {
  nlohmann::ordered_json per_scan;
  for (const auto& [module, ms] : c.per_scan_ms) per_scan[module] = {{"median_ms", ms.first}, {"p99_ms", ms.second}};
  return {{"wall_s", c.wall_s},
          {"cpu_s", c.cpu_s},
          {"cpu_percent", c.cpu_percent},
          {"peak_rss_mib", c.peak_rss_mib},
          {"data_s", c.data_s},
          {"scans", c.scans},
          {"real_time_factor", c.realTimeFactor()},
          {"backend_share", c.backend_share},
          {"per_scan", per_scan}};
}

/// NaN is not JSON: a figure that could not be computed is null.
void nullNonFinite(nlohmann::ordered_json& j) {
  if (j.is_number_float() && !std::isfinite(j.get<double>())) j = nullptr;
  if (j.is_structured())
    for (auto& x : j) nullNonFinite(x);
}

nlohmann::ordered_json cellJson(const Cell& c) {
  nlohmann::ordered_json j = nlohmann::ordered_json::object();
  if (!c.missing.empty()) j["missing"] = c.missing;
  if (c.traj) j["trajectory"] = trajJson(*c.traj);
  if (c.cost) j["cost"] = costJson(*c.cost);
  if (c.loops)
    j["loops"] = {{"keyframes", c.loops->keyframes},
                  {"revisits", c.loops->revisits},
                  {"attempts", c.loops->attempts},
                  {"accepted", c.loops->accepted},
                  {"wrong", c.loops->wrong},
                  {"precision_pct", c.loops->precision_pct},
                  {"recall_pct", c.loops->recall_pct},
                  {"worst_error_m", c.loops->worst_error_m},
                  {"worst_error_deg", c.loops->worst_error_deg},
                  {"verify_median_ms", c.loops->verify_median_ms}};
  return j;
}

nlohmann::ordered_json scenarioJson(const Scenario& s) {
  nlohmann::ordered_json j = {{"label", s.label}, {"seeds", s.seeds}};
  for (const auto& v : variants()) {
    nlohmann::ordered_json runs = nlohmann::ordered_json::array();
    for (size_t i = 0; i < s.seeds.size(); ++i) {
      auto c = cellJson(s.cells.at(v.id)[i]);
      c["seed"] = s.seeds[i];
      runs.push_back(c);
    }
    j["configurations"][v.id] = {{"label", v.label}, {"runs", runs}};
  }
  return j;
}

}  // namespace

nlohmann::ordered_json toJson(const Results& r) {
  nlohmann::ordered_json j = {{"commit", r.commit}, {"machine", r.machine}, {"mode", r.mode}, {"data_dir", r.data_dir}};
  for (const auto& e : r.experiments)
    j["experiments"].push_back(
        {{"name", e.name}, {"status", e.status}, {"seconds", e.seconds}, {"log", e.log}, {"command", e.command}});
  for (const auto& s : r.scenarios) j["scenarios"][s.id] = scenarioJson(s);
  for (const auto& k : r.kitti) j["kitti"][k.id] = scenarioJson(k);
  if (!r.kitti_absent.empty()) j["kitti_absent"] = r.kitti_absent;
  for (const auto& [id, c] : r.peers) j["peers"][id] = cellJson(c);
  for (const auto& [id, c] : r.cost) j["cost"][id] = cellJson(c);
  j["significance"] = nlohmann::ordered_json::array();
  for (const auto& m : significanceMetrics()) {
    const Scenario* s = find(r.scenarios, m.scenario);
    if (!s) continue;
    for (const auto& v : variants())
      if (v.id != "full")
        j["significance"].push_back({{"scenario", m.scenario},
                                     {"metric", m.label},
                                     {"configuration", v.id},
                                     {"against", "full"},
                                     {"result", significanceOf(s->cells.at(v.id), s->cells.at("full"), m.get)}});
  }
  nullNonFinite(j);
  return j;
}

}  // namespace gcslam::bench
