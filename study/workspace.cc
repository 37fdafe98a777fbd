#include "study/workspace.h"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <fstream>
#include <map>
#include <sstream>

namespace study {

namespace fs = std::filesystem;

namespace {

void write_atomically(const fs::path& path, const std::string& text) {
  const fs::path tmp = path.string() + ".tmp." + std::to_string(getpid());
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    out << text;
    out.flush();
    if (!out) throw StudyError("cannot write " + tmp.string());
  }
  fs::rename(tmp, path);
}

std::string read_file(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

std::string scene_file_name(const sim::io::SceneSpec& scene, const std::string& variant) {
  // runs/d2/p0.05/N128/seed0000.h5 (runs/<variant>/d2/...)
  const std::string run = run_relative_path(scene, 0, variant);
  std::string point = run.substr(5, run.rfind('/') - 5);  // d2/p0.05/N128 (<variant>/d2/...)
  for (char& c : point) {
    if (c == '/') c = '-';
  }
  return "scenes/" + point + ".toml";
}

}  // namespace

std::vector<ManifestEntry> read_manifest(const fs::path& manifest) {
  std::ifstream in(manifest);
  if (!in) throw StudyError(manifest.string() + ": no manifest (run `yieldscale study` first)");
  std::vector<ManifestEntry> entries;
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (line.empty() || line[0] == '#') continue;
    std::istringstream row(line);
    ManifestEntry e;
    if (!(row >> e.index >> e.run_id >> e.seed >> e.scene_file >> e.run_file)) {
      throw StudyError(manifest.string() + ":" + std::to_string(line_no) +
                       ": expected 'index run_id seed scene_file run_file'");
    }
    if (e.index != entries.size()) {
      throw StudyError(manifest.string() + ":" + std::to_string(line_no) +
                       ": indices must run 0, 1, 2, ...");
    }
    entries.push_back(e);
  }
  return entries;
}

std::vector<ManifestEntry> prepare_workspace(const StudySpec& spec, const fs::path& dir) {
  fs::create_directories(dir / "scenes");
  std::vector<ManifestEntry> entries;
  std::map<std::string, std::string> scenes;  // file -> canonical text
  for (const auto& run : spec.runs) {
    ManifestEntry e;
    e.index = run.index;
    e.run_id = run.run_id;
    e.seed = run.seed;
    e.scene_file = scene_file_name(run.scene, run.variant);
    e.run_file = run.relative_path;
    sim::io::SceneSpec scene = run.scene;
    scene.seed = spec.seed_start;  // one file per sweep point; the seed comes from the manifest
    scenes[e.scene_file] = sim::io::to_toml(scene);
    entries.push_back(e);
  }
  // Refuse a workspace whose runs were made with other settings.
  const fs::path manifest = dir / "manifest.tsv";
  if (fs::exists(manifest)) {
    std::map<std::string, std::string> old_ids;
    for (const auto& e : read_manifest(manifest)) old_ids[e.run_file] = e.run_id;
    for (const auto& e : entries) {
      const auto it = old_ids.find(e.run_file);
      if (it != old_ids.end() && it->second != e.run_id) {
        throw StudyError("workspace " + dir.string() + " holds " + e.run_file +
                         " made with different settings (run id " + it->second +
                         ", this study gives " + e.run_id +
                         "); use a new --out folder or remove the old runs");
      }
    }
  }
  for (const auto& [file, text] : scenes) {
    const fs::path p = dir / file;
    if (!fs::exists(p) || read_file(p) != text) write_atomically(p, text);
  }
  std::ostringstream m;
  m << "# index\trun_id\tseed\tscene_file\trun_file\n";
  for (const auto& e : entries) {
    m << e.index << '\t' << e.run_id << '\t' << e.seed << '\t' << e.scene_file << '\t' << e.run_file
      << '\n';
  }
  if (!fs::exists(manifest) || read_file(manifest) != m.str()) write_atomically(manifest, m.str());
  if (!fs::exists(dir / "study.toml") || read_file(dir / "study.toml") != spec.source_text) {
    write_atomically(dir / "study.toml", spec.source_text);
  }
  return entries;
}

std::optional<RunClaim> RunClaim::try_claim(const fs::path& run_file) {
  fs::create_directories(run_file.parent_path());
  const std::string lock = run_file.string() + ".lock";
  const int fd = ::open(lock.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (fd < 0) throw StudyError("cannot open claim file " + lock);
  if (::flock(fd, LOCK_EX | LOCK_NB) != 0) {
    ::close(fd);
    return std::nullopt;
  }
  return RunClaim(fd);
}

RunClaim::RunClaim(RunClaim&& other) noexcept : fd_(other.fd_) { other.fd_ = -1; }

RunClaim::~RunClaim() {
  if (fd_ >= 0) {
    ::flock(fd_, LOCK_UN);
    ::close(fd_);
  }
}

std::vector<ManifestEntry> shard_of(const std::vector<ManifestEntry>& all, std::size_t shard,
                                    std::size_t shards) {
  std::vector<ManifestEntry> out;
  for (const auto& e : all) {
    if (e.index % shards == shard) out.push_back(e);
  }
  return out;
}

}  // namespace study
