#include "pipeline/result_cache.h"

#include <chrono>
#include <cstring>
#include <fstream>
#include <sstream>
#include <system_error>
#include <thread>
#include <type_traits>
#include <vector>

namespace pipeline {
namespace {

constexpr char kMagic[8] = {'Y', 'S', 'R', 'U', 'N', 'C', 'A', '1'};
// Bump when RunResult or its encoding changes.
constexpr std::int64_t kFormatVersion = 1;
// Strings and vectors longer than this are defects, not data.
constexpr std::uint64_t kMaxLength = std::uint64_t{1} << 32;

std::uint64_t fnv1a(std::string_view text) {
  std::uint64_t hash = 1469598103934665603ull;
  for (const char c : text) {
    hash ^= static_cast<unsigned char>(c);
    hash *= 1099511628211ull;
  }
  return hash;
}

class Writer {
 public:
  template <typename T>
  void put(const T& value) {
    static_assert(std::is_trivially_copyable_v<T>);
    const auto* bytes = reinterpret_cast<const char*>(&value);
    out_.append(bytes, sizeof(T));
  }
  void put_string(const std::string& text) {
    put<std::uint64_t>(text.size());
    out_ += text;
  }
  template <typename T>
  void put_vector(const std::vector<T>& values) {
    put<std::uint64_t>(values.size());
    if (!values.empty()) {
      out_.append(reinterpret_cast<const char*>(values.data()), values.size() * sizeof(T));
    }
  }
  std::string take() { return std::move(out_); }

 private:
  std::string out_;
};

class Reader {
 public:
  explicit Reader(const std::string& bytes) : data_(bytes) {}
  template <typename T>
  bool get(T& value) {
    if (data_.size() - position_ < sizeof(T)) return false;
    std::memcpy(&value, data_.data() + position_, sizeof(T));
    position_ += sizeof(T);
    return true;
  }
  bool get_bool(bool& value) {
    std::uint8_t byte = 0;
    if (!get(byte) || byte > 1) return false;
    value = byte == 1;
    return true;
  }
  bool get_string(std::string& text) {
    std::uint64_t n = 0;
    if (!get(n) || n > kMaxLength || data_.size() - position_ < n) return false;
    text.assign(data_.data() + position_, n);
    position_ += n;
    return true;
  }
  template <typename T>
  bool get_vector(std::vector<T>& values) {
    std::uint64_t n = 0;
    if (!get(n) || n > kMaxLength / sizeof(T) || (data_.size() - position_) / sizeof(T) < n) {
      return false;
    }
    values.resize(n);
    if (n > 0) std::memcpy(values.data(), data_.data() + position_, n * sizeof(T));
    position_ += n * sizeof(T);
    return true;
  }
  bool at_end() const { return position_ == data_.size(); }

 private:
  const std::string& data_;
  std::size_t position_ = 0;
};

void put_bool(Writer& w, bool value) { w.put<std::uint8_t>(value ? 1 : 0); }

std::string read_all(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return {};
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

}  // namespace

FileIdentity identify(const std::filesystem::path& path) {
  FileIdentity identity;
  identity.path = std::filesystem::canonical(path).string();
  identity.size = std::filesystem::file_size(path);
  const auto time = std::filesystem::last_write_time(path);
  identity.mtime_ns =
      std::chrono::duration_cast<std::chrono::nanoseconds>(time.time_since_epoch()).count();
  return identity;
}

std::string encode(const RunResult& result) {
  Writer w;
  const RunInfo& info = result.info;
  w.put_string(info.path);
  w.put_string(info.run_id);
  w.put(info.seed);
  w.put<std::int32_t>(info.key.dimension);
  w.put<std::int32_t>(info.key.N);
  w.put(info.key.p_tilde);
  w.put(info.schema_version);
  w.put_string(info.program_version);
  w.put_string(info.git_revision);
  put_bool(w, info.complete);
  w.put(info.d_gamma);
  w.put(info.gamma_max);
  w.put(info.force_tol);
  w.put<std::uint64_t>(info.settings.size());
  for (const auto& [key, value] : info.settings) {
    w.put_string(key);
    w.put_string(value);
  }
  put_bool(w, info.has_energy);
  put_bool(w, info.has_contacts);
  put_bool(w, info.has_contact_changes);
  w.put(info.n_states);
  w.put(info.slip_threshold);

  const RunMeasures& m = result.measures;
  w.put(m.n_states);
  w.put(m.gamma_first);
  w.put(m.gamma_last);
  w.put(m.fraction.n_states);
  w.put_vector(m.fraction.n_at_or_above);
  w.put_vector(m.first_reach.gamma_ms);
  w.put(m.first_reach.n_reached);
  w.put(m.first_reach.censoring_gamma);
  w.put_vector(m.excursions.count);
  w.put_vector(m.excursions.sum);
  const SlipStatistics& s = m.slips;
  w.put(s.n_slips);
  w.put(s.strain_span);
  w.put(s.sum_stress_drop);
  w.put(s.n_energy);
  w.put(s.sum_energy_drop);
  w.put(s.n_contacts);
  w.put(s.sum_contacts_changed);
  w.put_vector(s.histogram);
  w.put(s.below_histogram);
  w.put(s.above_histogram);
  put_bool(w, m.has_contacts);
  const ContactStatistics& c = m.contacts;
  w.put(c.n_states);
  w.put(c.sum);
  w.put(c.n_undefined);
  w.put(c.bin_width);
  w.put_vector(c.bin_count);
  w.put_vector(c.bin_sum);
  return w.take();
}

std::optional<RunResult> decode(const std::string& bytes) {
  Reader r(bytes);
  RunResult result;
  RunInfo& info = result.info;
  std::int32_t dimension = 0;
  std::int32_t n = 0;
  std::uint64_t n_settings = 0;
  bool ok = r.get_string(info.path) && r.get_string(info.run_id) && r.get(info.seed) &&
            r.get(dimension) && r.get(n) && r.get(info.key.p_tilde) && r.get(info.schema_version) &&
            r.get_string(info.program_version) && r.get_string(info.git_revision) &&
            r.get_bool(info.complete) && r.get(info.d_gamma) && r.get(info.gamma_max) &&
            r.get(info.force_tol) && r.get(n_settings) && n_settings < kMaxLength;
  if (!ok) return std::nullopt;
  info.key.dimension = dimension;
  info.key.N = n;
  for (std::uint64_t k = 0; k < n_settings; ++k) {
    std::string key;
    std::string value;
    if (!r.get_string(key) || !r.get_string(value)) return std::nullopt;
    info.settings.emplace(std::move(key), std::move(value));
  }
  RunMeasures& m = result.measures;
  SlipStatistics& s = m.slips;
  ContactStatistics& c = m.contacts;
  ok = r.get_bool(info.has_energy) && r.get_bool(info.has_contacts) &&
       r.get_bool(info.has_contact_changes) && r.get(info.n_states) && r.get(info.slip_threshold) &&
       r.get(m.n_states) && r.get(m.gamma_first) && r.get(m.gamma_last) &&
       r.get(m.fraction.n_states) && r.get_vector(m.fraction.n_at_or_above) &&
       r.get_vector(m.first_reach.gamma_ms) && r.get(m.first_reach.n_reached) &&
       r.get(m.first_reach.censoring_gamma) && r.get_vector(m.excursions.count) &&
       r.get_vector(m.excursions.sum) && r.get(s.n_slips) && r.get(s.strain_span) &&
       r.get(s.sum_stress_drop) && r.get(s.n_energy) && r.get(s.sum_energy_drop) &&
       r.get(s.n_contacts) && r.get(s.sum_contacts_changed) && r.get_vector(s.histogram) &&
       r.get(s.below_histogram) && r.get(s.above_histogram) && r.get_bool(m.has_contacts) &&
       r.get(c.n_states) && r.get(c.sum) && r.get(c.n_undefined) && r.get(c.bin_width) &&
       r.get_vector(c.bin_count) && r.get_vector(c.bin_sum) && r.at_end();
  if (!ok) return std::nullopt;
  const std::size_t grid = m.fraction.n_at_or_above.size();
  if (m.first_reach.gamma_ms.size() != grid || m.excursions.count.size() != grid ||
      m.excursions.sum.size() != grid || c.bin_count.size() != c.bin_sum.size()) {
    return std::nullopt;
  }
  return result;
}

ResultCache::ResultCache(std::filesystem::path dir, std::string settings_fingerprint,
                         std::string version)
    : dir_(std::move(dir)),
      fingerprint_(std::move(settings_fingerprint)),
      version_(std::move(version)) {}

std::filesystem::path ResultCache::entry_path(const FileIdentity& identity) const {
  char name[32];
  std::snprintf(name, sizeof name, "%016llx.run",
                static_cast<unsigned long long>(fnv1a(identity.path)));
  return dir_ / name;
}

std::optional<RunResult> ResultCache::load(const FileIdentity& identity) const {
  const std::string bytes = read_all(entry_path(identity));
  if (bytes.size() < sizeof kMagic || std::memcmp(bytes.data(), kMagic, sizeof kMagic) != 0) {
    return std::nullopt;
  }
  const std::string body = bytes.substr(sizeof kMagic);
  Reader r(body);
  std::int64_t format = 0;
  std::string fingerprint;
  std::string version;
  FileIdentity stored;
  std::string payload;
  if (!r.get(format) || format != kFormatVersion || !r.get_string(fingerprint) ||
      !r.get_string(version) || !r.get_string(stored.path) || !r.get(stored.size) ||
      !r.get(stored.mtime_ns) || !r.get_string(payload) || !r.at_end()) {
    return std::nullopt;
  }
  if (fingerprint != fingerprint_ || version != version_ || !(stored == identity)) {
    return std::nullopt;
  }
  return decode(payload);
}

bool ResultCache::store(const FileIdentity& identity, const RunResult& result) const {
  Writer w;
  w.put(kFormatVersion);
  w.put_string(fingerprint_);
  w.put_string(version_);
  w.put_string(identity.path);
  w.put(identity.size);
  w.put(identity.mtime_ns);
  w.put_string(encode(result));
  const std::string body = w.take();

  const std::filesystem::path path = entry_path(identity);
  std::ostringstream suffix;
  suffix << ".partial." << std::this_thread::get_id();
  std::filesystem::path temporary = path;
  temporary += suffix.str();
  {
    std::ofstream out(temporary, std::ios::binary | std::ios::trunc);
    out.write(kMagic, sizeof kMagic);
    out.write(body.data(), static_cast<std::streamsize>(body.size()));
    if (!out) {
      std::error_code ignored;
      std::filesystem::remove(temporary, ignored);
      return false;
    }
  }
  std::error_code error;
  std::filesystem::rename(temporary, path, error);
  if (!error) return true;
  std::filesystem::remove(temporary, error);
  return false;
}

}  // namespace pipeline
