#include "study/figure_data.h"

#include <algorithm>
#include <charconv>
#include <fstream>
#include <map>

#include "sim/io/run_file.h"
#include "sim/io/scene.h"
#include "sim/io/trajectory_schema.h"

namespace study {

namespace fs = std::filesystem;

namespace {

std::string num(double v) {
  char buf[32];
  auto [end, ec] = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, end);
}

struct Point {
  int d;
  double p;
  int n;
  std::uint64_t seed;
  fs::path file;
};

}  // namespace

void write_figure_data(const fs::path& workspace, const std::vector<ManifestEntry>& entries,
                       const fs::path& out_dir, std::size_t max_points) {
  fs::create_directories(out_dir);
  // The lowest-seed run of every (d, p~, N).
  std::map<std::tuple<int, double, int>, Point> first;
  for (const auto& e : entries) {
    const auto scene = sim::io::load_scene(workspace / e.scene_file);
    const auto key = std::make_tuple(scene.dimension, scene.p_tilde, scene.N);
    auto it = first.find(key);
    if (it == first.end() || e.seed < it->second.seed) {
      first[key] = Point{scene.dimension, scene.p_tilde, scene.N, e.seed, workspace / e.run_file};
    }
  }
  // Smallest and largest size per (d, p~).
  std::map<std::pair<int, double>, std::vector<Point>> by_pressure;
  for (const auto& [k, p] : first) by_pressure[{p.d, p.p}].push_back(p);

  std::ofstream traces(out_dir / "traces.csv");
  traces << "d,N,p_tilde,seed,gamma,mu\n";
  for (auto& [k, points] : by_pressure) {
    std::sort(points.begin(), points.end(), [](auto& a, auto& b) { return a.n < b.n; });
    std::vector<Point> chosen = {points.front()};
    if (points.size() > 1) chosen.push_back(points.back());
    for (const auto& p : chosen) {
      const auto reader = sim::io::RunFileReader::open(p.file);
      const auto gamma = reader.read(schema::kShearStrain);
      const auto mu = reader.read(schema::kStressRatio);
      const std::size_t stride = std::max<std::size_t>(1, gamma.size() / max_points);
      for (std::size_t i = 0; i < gamma.size() && i < mu.size(); i += stride) {
        traces << p.d << ',' << p.n << ',' << num(p.p) << ',' << p.seed << ',' << num(gamma[i])
               << ',' << num(mu[i]) << '\n';
      }
    }
  }

  std::ofstream snaps(out_dir / "snapshots.csv");
  snaps << "d,N,p_tilde,seed,Lx,Ly,offset,x,y,z,diameter\n";
  std::map<int, std::vector<Point>> smallest_by_d;
  for (auto& [k, points] : by_pressure) smallest_by_d[k.first].push_back(points.front());
  for (auto& [d, points] : smallest_by_d) {
    std::sort(points.begin(), points.end(), [](auto& a, auto& b) { return a.p < b.p; });
    std::vector<Point> chosen = {points.front()};
    if (points.size() > 1) chosen.push_back(points.back());
    for (const auto& p : chosen) {
      const auto reader = sim::io::RunFileReader::open(p.file);
      const auto steps = reader.snapshot_steps();
      if (steps.empty()) continue;
      const auto s = reader.read_snapshot(steps.size() - 1);
      for (std::size_t i = 0; i < s.size(); ++i) {
        const double z = s.dimension == 3 ? s.position[i * 3 + 2] : 0.0;
        snaps << p.d << ',' << p.n << ',' << num(p.p) << ',' << p.seed << ','
              << num(s.box_lengths[0]) << ',' << num(s.box_lengths[1]) << ',' << num(s.offset)
              << ',' << num(s.position[i * s.dimension]) << ','
              << num(s.position[i * s.dimension + 1]) << ',' << num(z) << ',' << num(s.diameter[i])
              << '\n';
      }
    }
  }
}

}  // namespace study
