#include "pipeline/run_reader.h"

#include <toml++/toml.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <map>
#include <optional>
#include <system_error>
#include <vector>

#include "common/format.h"
#include "common/json_writer.h"
#include "h5/file.h"
#include "pipeline/chunk_codec.h"
#include "sim/io/trajectory_schema.h"

namespace pipeline {
namespace {

namespace fs = std::filesystem;

std::string text(std::string_view s) { return std::string(s); }

std::string observable_path(std::string_view series, std::string_view leaf) {
  return text(schema::kObservables) + "/" + text(series) + "/" + text(leaf);
}

[[noreturn]] void fail(RunProblem problem, const std::string& message) {
  throw BadRunError(problem, message);
}

// NOTE: a plain read-only open first, then SWMR read, then ignoring the writer marks. A
// complete run opens read-only. A file whose SWMR writer is running or was killed is marked open
// for write: only a SWMR read opens it. A writer killed while setting `complete` leaves marks no
// read mode accepts, hence the last attempt (what h5clear does). SWMR read is tried only for a
// file marked open for write because it retries failed metadata checksums with sleeps, which
// turns a corrupt file into a hang of minutes; read-only fails on one at once.
h5::File open_for_reading(const fs::path& path) {
  std::string read_only_error;
  try {
    return h5::File::open(path, h5::OpenMode::kReadOnly);
  } catch (const h5::Error& e) {
    read_only_error = e.what();
  }
  const bool open_for_write = read_only_error.find("already open for write") != std::string::npos ||
                              read_only_error.find("unable to lock file") != std::string::npos;
  if (!open_for_write) {
    fail(RunProblem::kCorrupt,
         path.string() + ": HDF5 cannot open it (truncated or corrupt?): " + read_only_error);
  }
  for (const h5::OpenMode mode :
       {h5::OpenMode::kSwmrRead, h5::OpenMode::kReadOnlyIgnoringWriterMarks}) {
    try {
      return h5::File::open(path, mode);
    } catch (const h5::Error&) {
    }
  }
  fail(RunProblem::kCorrupt,
       path.string() + ": HDF5 cannot open it (truncated or corrupt?): " + read_only_error);
}

// The text of a scalar attribute, for the settings comparison; throws BadRunError(kBadShape) for
// kinds a scene setting cannot have.
std::string attribute_text(const h5::Group& group, const std::string& name) {
  switch (group.attribute_kind(name)) {
    case h5::AttributeKind::kBool:
      return group.read_bool_attribute(name) ? "true" : "false";
    case h5::AttributeKind::kInt64:
      return std::to_string(group.read_int64_attribute(name));
    case h5::AttributeKind::kUInt64:
      return std::to_string(group.read_uint64_attribute(name));
    case h5::AttributeKind::kDouble:
      return common::round_trip(group.read_double_attribute(name));
    case h5::AttributeKind::kString:
      return group.read_string_attribute(name);
    default:
      fail(RunProblem::kBadShape,
           group.where() + ": attribute '" + name + "' is not a scalar bool, number or string");
  }
}

// Flattens a TOML table into dotted keys with the text attribute_text() gives the same value
// (arrays as comma-joined elements, as the run file stores them).
void flatten(const toml::table& table, const std::string& prefix,
             std::map<std::string, std::string>& out) {
  for (const auto& [key, node] : table) {
    const std::string dotted =
        prefix.empty() ? std::string(key.str()) : prefix + "." + std::string(key.str());
    if (const toml::table* sub = node.as_table()) {
      flatten(*sub, dotted, out);
      continue;
    }
    if (is_unchecked_setting(dotted)) continue;
    const auto scalar = [](const toml::node& n) -> std::string {
      if (const auto* b = n.as_boolean()) return b->get() ? "true" : "false";
      if (const auto* i = n.as_integer()) return std::to_string(i->get());
      if (const auto* f = n.as_floating_point()) return common::round_trip(f->get());
      if (const auto* t = n.as_string()) return t->get();
      return "<not a scalar>";
    };
    if (const toml::array* array = node.as_array()) {
      std::string joined;
      for (const toml::node& element : *array) {
        joined += (joined.empty() ? "" : ",") + scalar(element);
      }
      out[dotted] = joined;
    } else {
      out[dotted] = scalar(node);
    }
  }
}

void settings_from_scene(const std::string& scene, RunInfo& info) {
  try {
    flatten(toml::parse(scene, info.path + ":/parameters/scene"), "", info.settings);
  } catch (const toml::parse_error& e) {
    fail(RunProblem::kBadValue,
         info.path + ":" + text(schema::kParameters) +
             ": attribute 'scene' is not valid TOML: " + std::string(e.description()));
  }
}

// Attribute access that classifies failures: missing -> kMissingData, wrong kind -> kBadShape.
class Attributes {
 public:
  explicit Attributes(const h5::Group& group) : group_(group) {}

  bool has(std::string_view name) const { return group_.has_attribute(name); }

  void require(std::string_view name) const {
    if (!has(name)) {
      fail(RunProblem::kMissingData,
           group_.where() + ": attribute '" + text(name) + "' is missing");
    }
  }
  template <typename Read>
  auto read(std::string_view name, const char* expected, Read read_value) const {
    require(name);
    try {
      return read_value(group_, name);
    } catch (const h5::Error&) {
      fail(RunProblem::kBadShape,
           group_.where() + ": attribute '" + text(name) + "' is not " + expected);
    }
  }
  std::int64_t integer(std::string_view name) const {
    return read(name, "an integer",
                [](const h5::Group& g, std::string_view n) { return g.read_int64_attribute(n); });
  }
  double number(std::string_view name) const {
    require(name);
    const h5::AttributeKind kind = group_.attribute_kind(name);
    if (kind == h5::AttributeKind::kInt64) return static_cast<double>(integer(name));
    if (kind == h5::AttributeKind::kUInt64) return static_cast<double>(unsigned_integer(name));
    return read(name, "a number",
                [](const h5::Group& g, std::string_view n) { return g.read_double_attribute(n); });
  }
  std::string string(std::string_view name) const {
    return read(name, "a string",
                [](const h5::Group& g, std::string_view n) { return g.read_string_attribute(n); });
  }
  std::uint64_t unsigned_integer(std::string_view name) const {
    return read(name, "a non-negative integer",
                [](const h5::Group& g, std::string_view n) { return g.read_uint64_attribute(n); });
  }
  bool flag(std::string_view name) const {
    require(name);
    if (group_.attribute_kind(name) == h5::AttributeKind::kBool) {
      return read(name, "a flag",
                  [](const h5::Group& g, std::string_view n) { return g.read_bool_attribute(n); });
    }
    return integer(name) != 0;
  }

 private:
  const h5::Group& group_;
};

}  // namespace

std::string_view to_string(RunProblem problem) {
  switch (problem) {
    case RunProblem::kUnreadable:
      return "unreadable";
    case RunProblem::kNotHdf5:
      return "not_hdf5";
    case RunProblem::kCorrupt:
      return "corrupt";
    case RunProblem::kForeign:
      return "not_a_run_file";
    case RunProblem::kSchemaVersion:
      return "schema_version";
    case RunProblem::kMissingData:
      return "missing_data";
    case RunProblem::kBadShape:
      return "bad_shape";
    case RunProblem::kBadValue:
      return "bad_value";
    case RunProblem::kNonFinite:
      return "non_finite";
    case RunProblem::kInconsistent:
      return "inconsistent";
    case RunProblem::kEmpty:
      return "empty";
    case RunProblem::kIncomplete:
      return "incomplete";
    case RunProblem::kMixedSettings:
      return "mixed_settings";
  }
  return "unknown";
}

std::mutex& hdf5_mutex() {
  // NOTE: process-wide by necessity: it guards the one HDF5 library of the process.
  static std::mutex mutex;
  return mutex;
}

// One series: /observables/<name>/{step, value}, and its rows of the current block.
//
// Values are read one of two ways. Chunked datasets with a pipeline chunk_codec.h decodes
// (shuffle and deflate, as run files are written) are read as stored chunk bytes under the
// lock and decoded after it, so that threads decompress in parallel; anything else is read by
// HDF5 with a hyperslab, under the lock.
struct Series {
  std::string name;
  h5::Dataset step;
  h5::Dataset value;
  std::vector<double> rows;
  // The chunked path: rows per chunk (0: HDF5 reads), stored type and filters.
  std::size_t chunk_rows = 0;
  h5::Type type = h5::Type::kFloat64;
  std::vector<int> filters;
  // The last decoded chunk (blocks need not end on chunk boundaries).
  std::size_t cached_first = std::numeric_limits<std::size_t>::max();
  std::vector<double> cached;
  bool present() const { return value.valid(); }
};

// A chunk read under the lock, decoded after it.
struct PendingChunk {
  Series* series;
  std::size_t first_row;
  std::uint32_t mask;
  std::vector<unsigned char> bytes;
};

struct RunReader::Impl {
  fs::path path;
  RunReaderOptions options;
  RunInfo info;
  h5::File file;
  Series gamma, mu, pressure, energy, z, z_iso, rattlers, made, broken;
  std::vector<double> z_iso_rows;    // computed from rattlers when Z_iso is not recorded
  std::vector<double> changed_rows;  // made + broken
  std::size_t position = 0;
  double last_gamma = 0.0;
  std::vector<unsigned char> plain;    // decoded chunk bytes, reused
  std::vector<unsigned char> scratch;  // inflated, still shuffled bytes, reused

  std::vector<Series*> used() {
    std::vector<Series*> list;
    for (Series* s : {&gamma, &mu, &pressure, &energy, &z, &z_iso, &rattlers, &made, &broken}) {
      if (s->present()) list.push_back(s);
    }
    return list;
  }
};

namespace {

// Opens /observables/<name>; a missing series is an error only when `required`. The step
// dataset must exist; it is opened (and checked) only with `with_steps`: the writer appends a
// row to every series at once, so shear_strain's steps stand for all.
void open_series(const h5::Group& root, std::string_view name, bool required, Series& series,
                 bool with_steps = false) {
  series.name = text(name);
  const std::string value_path = observable_path(name, schema::kValue);
  const std::string step_path = observable_path(name, schema::kStep);
  if (!root.exists(value_path) || !root.exists(step_path)) {
    if (!required) return;
    fail(RunProblem::kMissingData,
         root.file_name() + ":" + (root.exists(value_path) ? step_path : value_path) +
             " is missing (a run file always records " + text(name) + ")");
  }
  h5::Dataset value = root.open_dataset(value_path);
  h5::Dataset step = with_steps ? root.open_dataset(step_path) : h5::Dataset();
  for (const h5::Dataset* d : {&value, &step}) {
    if (!d->valid()) continue;
    if (d->shape().size() != 1) {
      std::string shape = "[";
      for (const std::size_t n : d->shape())
        shape += (shape.size() > 1 ? "," : "") + std::to_string(n);
      fail(RunProblem::kBadShape, d->where() + ": shape " + shape + "], expected [T]");
    }
    try {
      (void)d->type();
    } catch (const h5::Error&) {
      fail(RunProblem::kBadShape, d->where() + ": not a float64 or integer dataset");
    }
  }
  if (step.valid() && step.type() == h5::Type::kFloat64) {
    fail(RunProblem::kBadShape, step.where() + ": steps must be integers");
  }
  if (const std::optional<h5::ChunkLayout> layout = value.chunk_layout();
      layout && layout->chunk_shape.size() == 1 && layout->chunk_shape[0] > 0 &&
      layout->little_endian && decodable(layout->filters) &&
      layout->element_size == (value.type() == h5::Type::kInt32 ? 4u : 8u)) {
    series.chunk_rows = layout->chunk_shape[0];
    series.type = value.type();
    series.filters = layout->filters;
  }
  series.value = std::move(value);
  series.step = std::move(step);
}

// Decodes one stored chunk into its series' cache, converting to double.
void decode(PendingChunk& chunk, std::vector<unsigned char>& plain,
            std::vector<unsigned char>& scratch, const fs::path& path) {
  Series& s = *chunk.series;
  const std::size_t element_size = s.type == h5::Type::kInt32 ? 4 : 8;
  plain.resize(s.chunk_rows * element_size);
  std::string error;
  if (chunk.bytes.empty()) {
    fail(RunProblem::kCorrupt, path.string() + ":" + s.value.path() + ": chunk at row " +
                                   std::to_string(chunk.first_row) + " was never written");
  }
  if (!decode_chunk(chunk.bytes, s.filters, chunk.mask, element_size, plain, scratch, error)) {
    fail(RunProblem::kCorrupt, path.string() + ":" + s.value.path() + ": chunk at row " +
                                   std::to_string(chunk.first_row) + ": " + error);
  }
  s.cached.resize(s.chunk_rows);
  switch (s.type) {
    case h5::Type::kFloat64:
      std::memcpy(s.cached.data(), plain.data(), plain.size());
      break;
    case h5::Type::kInt64:
      for (std::size_t i = 0; i < s.chunk_rows; ++i) {
        std::int64_t v;
        std::memcpy(&v, plain.data() + 8 * i, 8);
        s.cached[i] = static_cast<double>(v);
      }
      break;
    case h5::Type::kInt32:
      for (std::size_t i = 0; i < s.chunk_rows; ++i) {
        std::int32_t v;
        std::memcpy(&v, plain.data() + 4 * i, 4);
        s.cached[i] = static_cast<double>(v);
      }
      break;
  }
  s.cached_first = chunk.first_row;
}

// Copies the rows of [start, start + count) that the cached chunk holds into s.rows.
void copy_from_cache(Series& s, std::size_t start, std::size_t count) {
  const std::size_t begin = std::max(start, s.cached_first);
  const std::size_t end = std::min(start + count, s.cached_first + s.chunk_rows);
  if (begin >= end) return;
  std::memcpy(s.rows.data() + (begin - start), s.cached.data() + (begin - s.cached_first),
              (end - begin) * sizeof(double));
}

void require_finite(const Series& series, std::size_t first_row, const fs::path& path) {
  for (std::size_t i = 0; i < series.rows.size(); ++i) {
    if (!std::isfinite(series.rows[i])) {
      fail(RunProblem::kNonFinite,
           path.string() + ":" + observable_path(series.name, schema::kValue) + ": " +
               common::round_trip(series.rows[i]) + " in row " + std::to_string(first_row + i));
    }
  }
}

}  // namespace

RunReader::RunReader(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
RunReader::RunReader(RunReader&&) noexcept = default;

// Closing handles calls HDF5: an Impl is destroyed only under the lock.
RunReader& RunReader::operator=(RunReader&& other) noexcept {
  if (this != &other) {
    if (impl_) {
      const std::lock_guard<std::mutex> lock(hdf5_mutex());
      impl_.reset();
    }
    impl_ = std::move(other.impl_);
  }
  return *this;
}

RunReader::~RunReader() {
  if (impl_) {
    const std::lock_guard<std::mutex> lock(hdf5_mutex());
    impl_.reset();
  }
}

const RunInfo& RunReader::info() const { return impl_->info; }

RunReader RunReader::open(const fs::path& path, const RunReaderOptions& options) {
  const std::string name = path.string();
  std::error_code error;
  if (!fs::exists(path, error)) fail(RunProblem::kUnreadable, name + ": no such file");
  if (!fs::is_regular_file(path, error)) {
    fail(RunProblem::kUnreadable, name + ": not a regular file");
  }
  if (options.block_rows == 0) throw std::invalid_argument("RunReaderOptions: block_rows is 0");

  std::unique_lock<std::mutex> lock(hdf5_mutex());
  // Declared after the lock: destroyed (closing its handles) while the lock is still held.
  auto impl = std::make_unique<Impl>();
  std::string scene;  // the resolved scene (TOML), the source of the settings when present
  try {
    impl->path = path;
    impl->options = options;
    RunInfo& info = impl->info;
    info.path = name;
    if (!h5::File::is_hdf5(path)) {
      fail(RunProblem::kNotHdf5, name + ": not an HDF5 file (no HDF5 signature)");
    }
    impl->file = open_for_reading(path);
    const h5::Group root = impl->file.root();
    if (!root.exists(schema::kParameters)) {
      fail(RunProblem::kForeign,
           name + ": no " + text(schema::kParameters) + " group; not a yieldscale run file");
    }
    const h5::Group parameters = root.open_group(schema::kParameters);
    const Attributes attributes(parameters);
    if (!attributes.has(schema::kAttrSchemaVersion)) {
      fail(RunProblem::kForeign, parameters.where() + ": no attribute '" +
                                     text(schema::kAttrSchemaVersion) +
                                     "'; not a yieldscale run file");
    }
    info.schema_version = attributes.integer(schema::kAttrSchemaVersion);
    if (info.schema_version != schema::kVersion) {
      fail(RunProblem::kSchemaVersion,
           name + ": schema version " + std::to_string(info.schema_version) +
               ", this program reads version " + std::to_string(schema::kVersion));
    }
    info.run_id = attributes.string(schema::kAttrRunId);
    info.seed = attributes.unsigned_integer(schema::kAttrSeed);
    info.complete = attributes.flag(schema::kAttrComplete);
    if (attributes.has(schema::kAttrProgramVersion)) {
      info.program_version = attributes.string(schema::kAttrProgramVersion);
    }
    if (attributes.has(schema::kAttrGitRevision)) {
      info.git_revision = attributes.string(schema::kAttrGitRevision);
    }

    std::int64_t dimension = 0;
    if (attributes.has("dimension")) {
      dimension = attributes.integer("dimension");
    } else if (root.exists(schema::kBox) &&
               root.open_group(schema::kBox).has_attribute("dimension")) {
      const h5::Group box = root.open_group(schema::kBox);
      dimension = Attributes(box).integer("dimension");
    } else {
      attributes.require("dimension");
    }
    if (dimension != 2 && dimension != 3) {
      fail(RunProblem::kBadValue,
           parameters.where() + ": dimension " + std::to_string(dimension) + ", expected 2 or 3");
    }
    const std::int64_t n = attributes.integer("N");
    if (n < 1 || n > std::int64_t{1} << 31) {
      fail(RunProblem::kBadValue, parameters.where() + ": N = " + std::to_string(n));
    }
    const double p_tilde = attributes.number("p_tilde");
    if (!(p_tilde > 0.0) || !std::isfinite(p_tilde)) {
      fail(RunProblem::kBadValue,
           parameters.where() + ": p_tilde = " + common::round_trip(p_tilde));
    }
    info.key = EnsembleKey{static_cast<int>(dimension), static_cast<int>(n), p_tilde};
    if (attributes.has("d_gamma")) info.d_gamma = attributes.number("d_gamma");
    if (attributes.has("gamma_max")) info.gamma_max = attributes.number("gamma_max");
    if (attributes.has("relax.force_tol")) info.force_tol = attributes.number("relax.force_tol");
    // Every scalar setting is an attribute and also a key of the resolved scene: one string
    // attribute instead of dozens of attribute reads under the lock. Without a scene, the
    // attributes.
    if (attributes.has(schema::kAttrScene)) {
      scene = attributes.string(schema::kAttrScene);
    } else {
      for (const std::string& key : parameters.attribute_names()) {
        if (!is_unchecked_setting(key)) info.settings[key] = attribute_text(parameters, key);
      }
    }

    if (!root.exists(schema::kObservables)) {
      fail(RunProblem::kMissingData, name + ": no " + text(schema::kObservables) + " group");
    }
    open_series(root, schema::kShearStrain, true, impl->gamma, true);
    open_series(root, schema::kStressRatio, true, impl->mu);
    if (options.read_pressure) open_series(root, schema::kPressure, false, impl->pressure);
    if (options.read_energy) open_series(root, schema::kPotentialEnergy, false, impl->energy);
    if (options.read_contacts) {
      open_series(root, schema::kContactNumber, false, impl->z);
      if (impl->z.present()) {
        open_series(root, schema::kIsostaticContactNumber, false, impl->z_iso);
        if (!impl->z_iso.present()) open_series(root, schema::kRattlers, false, impl->rattlers);
        if (!impl->z_iso.present() && !impl->rattlers.present()) impl->z = Series{};
      }
      open_series(root, schema::kContactsMade, false, impl->made);
      open_series(root, schema::kContactsBroken, false, impl->broken);
      if (!impl->made.present() || !impl->broken.present()) {
        impl->made = Series{};
        impl->broken = Series{};
      }
    }
    info.has_energy = impl->energy.present();
    info.has_contacts = impl->z.present();
    info.has_contact_changes = impl->made.present();

    // The readable length: the shortest extent (a writer flushes step and value of every
    // series together, but a reader may see a flush half done).
    const std::vector<Series*> used = impl->used();
    const std::size_t step_rows = impl->gamma.step.rows();
    std::size_t rows = step_rows;
    for (const Series* s : used) rows = std::min(rows, s->value.rows());
    if (info.complete) {
      for (const Series* s : used) {
        if (s->value.rows() != rows || step_rows != rows) {
          fail(RunProblem::kInconsistent,
               name + ": complete run with series of different lengths: " +
                   text(schema::kShearStrain) + " has " + std::to_string(step_rows) + " steps, " +
                   s->name + " " + std::to_string(s->value.rows()) + " rows");
        }
      }
    }
    if (rows == 0) {
      fail(RunProblem::kEmpty, name + (info.complete ? ": the run has no states"
                                                     : ": no states flushed yet (incomplete run)"));
    }
    info.n_states = static_cast<std::int64_t>(rows);
    // The steps increase from the first state to the last (the order of the states between is
    // checked on the strains while streaming; steps are not read again).
    const std::vector<std::int64_t> first = impl->gamma.step.read_int64(0, 1);
    const std::vector<std::int64_t> last = impl->gamma.step.read_int64(rows - 1, 1);
    if (rows > 1 && !(last[0] > first[0])) {
      fail(RunProblem::kInconsistent, name + ":" +
                                          observable_path(schema::kShearStrain, schema::kStep) +
                                          ": steps do not increase");
    }
  } catch (const h5::Error& e) {
    fail(RunProblem::kCorrupt, name + ": " + e.what());
  }
  // The settings from the scene text, parsed outside the lock. On failure, the handles are
  // closed under the lock again.
  lock.unlock();
  try {
    if (!scene.empty()) settings_from_scene(scene, impl->info);
  } catch (...) {
    lock.lock();
    impl.reset();
    throw;
  }
  return RunReader(std::move(impl));
}

bool RunReader::next(StateBlock& block) {
  Impl& r = *impl_;
  const auto total = static_cast<std::size_t>(r.info.n_states);
  if (r.position >= total) return false;
  const std::size_t start = r.position;
  const std::size_t count = std::min(r.options.block_rows, total - start);
  const std::vector<Series*> used = r.used();
  std::vector<PendingChunk> pending;
  {
    const std::lock_guard<std::mutex> lock(hdf5_mutex());
    try {
      for (Series* s : used) {
        if (s->chunk_rows == 0) {
          s->rows = s->value.read_float64(start, count);
          continue;
        }
        s->rows.resize(count);
        for (std::size_t first = start - start % s->chunk_rows; first < start + count;
             first += s->chunk_rows) {
          if (first == s->cached_first) continue;
          PendingChunk chunk{s, first, 0, {}};
          chunk.bytes = s->value.read_chunk(first, &chunk.mask);
          pending.push_back(std::move(chunk));
        }
      }
    } catch (const h5::Error& e) {
      fail(RunProblem::kCorrupt, r.path.string() + ": reading rows " + std::to_string(start) +
                                     ".." + std::to_string(start + count - 1) + ": " + e.what());
    }
  }
  // Decompression, outside the lock. Chunks come in row order per series: the cache holds the
  // one decoded last, which a block ending inside it leaves for the next block.
  for (Series* s : used) {
    if (s->chunk_rows > 0) copy_from_cache(*s, start, count);
  }
  for (PendingChunk& chunk : pending) {
    decode(chunk, r.plain, r.scratch, r.path);
    copy_from_cache(*chunk.series, start, count);
  }
  for (const Series* s : used) require_finite(*s, start, r.path);
  for (std::size_t i = 0; i < count; ++i) {
    const double previous_gamma = i > 0 ? r.gamma.rows[i - 1] : r.last_gamma;
    if ((start > 0 || i > 0) && !(r.gamma.rows[i] > previous_gamma)) {
      fail(RunProblem::kInconsistent,
           r.path.string() + ":" + observable_path(schema::kShearStrain, schema::kValue) +
               ": strain does not increase at row " + std::to_string(start + i));
    }
  }
  r.last_gamma = r.gamma.rows[count - 1];

  block = StateBlock{};
  block.first = static_cast<std::int64_t>(start);
  block.gamma = r.gamma.rows;
  block.mu = r.mu.rows;
  if (r.pressure.present()) block.pressure = r.pressure.rows;
  if (r.energy.present()) block.energy = r.energy.rows;
  if (r.z.present()) {
    block.z = r.z.rows;
    if (r.z_iso.present()) {
      block.z_iso = r.z_iso.rows;
    } else {
      // Z_iso = 2 (d (N - N_r) - d + 1) / (N - N_r); 0 (no ratio) when every grain rattles.
      const double d = r.info.key.dimension;
      const double n = r.info.key.N;
      r.z_iso_rows.resize(count);
      for (std::size_t i = 0; i < count; ++i) {
        const double active = n - r.rattlers.rows[i];
        r.z_iso_rows[i] = active > 0.0 ? 2.0 * (d * active - d + 1.0) / active : 0.0;
      }
      block.z_iso = r.z_iso_rows;
    }
  }
  if (r.made.present()) {
    r.changed_rows.resize(count);
    for (std::size_t i = 0; i < count; ++i) r.changed_rows[i] = r.made.rows[i] + r.broken.rows[i];
    block.contacts_changed = r.changed_rows;
  }
  r.position = start + count;
  return true;
}

}  // namespace pipeline
