#include "sim/io/run_file.h"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <functional>
#include <numeric>

#include "h5/file.h"
#include "sim/io/trajectory_schema.h"
#include "yieldscale/version.h"

namespace sim::io {
namespace {

namespace fs = std::filesystem;

// NOTE: HDF5 1.10.8 and crash safety, as measured on this build:
//  - SWMR write mode (latest file format, every object created before H5Fstart_swmr_write)
//    keeps the file consistent at every moment: after a SIGKILL it opens with
//    H5F_ACC_SWMR_READ (a plain read-only open refuses it: "file is already open for write")
//    and holds every row written before the last H5Fflush.
//  - Under SWMR the library never reuses file space it frees. A compressed chunk that is
//    rewritten with more rows gets new space each time, so flushing a 4096-row chunk every 100
//    rows made files 20 times larger than their data. Hence chunk length = flush_every and
//    flushes at multiples of it: a chunk is written once, except after an extra flush
//    (snapshot, checkpoint), which costs one partial chunk per series. Fixed datasets
//    (checkpoint slots) are contiguous and overwritten in place.
//  - A SIGKILL can tear a write() that spans pages, and a torn metadata entry fails its
//    checksum for good (SWMR assumes atomic writes): files use paged aggregation so that small
//    entries never span pages, and SWMR readers give up after about a second instead of
//    retrying for ever (h5/file.cc).
//  - Setting `complete` needs the file reopened without SWMR (attributes must not change
//    under SWMR). Readers take no file lock, so this works while they hold the file. A writer
//    killed inside that window leaves the file marked "open for write, not SWMR", which
//    neither SWMR nor plain reads accept; the reader then opens it ignoring those marks.
//  - All opens of one file in a process share one library-side view; refreshing it through
//    one handle while another is open corrupts the other's objects, so readers refresh only
//    while they are the file's sole handle.

constexpr std::array<std::string_view, 2> kSlotNames = {"slot0", "slot1"};
constexpr std::string_view kSlotStep = "step";               // int64 scalar, -1 while empty
constexpr std::string_view kSlotRows = "rows";               // int64 scalar: series rows
constexpr std::string_view kSlotSnapshots = "snapshots";     // int64 scalar: snapshots
constexpr std::string_view kSlotStrain = "strain";           // float64 scalar
constexpr std::string_view kSlotPosition = "position";       // float64 [N d]
constexpr std::string_view kSlotBoxLengths = "box_lengths";  // float64 [d]
constexpr std::string_view kSlotExtra = "extra";             // float64 [checkpoint_extra]
constexpr std::string_view kSlotChecksum = "checksum";       // int64 scalar, FNV-1a bits
constexpr std::string_view kAttrFlushEvery = "flush_every";  // on /checkpoint
constexpr std::string_view kH5mdAuthor = "/h5md/author";
constexpr std::string_view kH5mdCreator = "/h5md/creator";
constexpr std::string_view kCreatorName = "yieldscale";

constexpr std::array<std::string_view, 7> kReservedAttributes = {
    schema::kAttrSchemaVersion, schema::kAttrProgramVersion, schema::kAttrGitRevision,
    schema::kAttrRunId,         schema::kAttrSeed,           schema::kAttrScene,
    schema::kAttrComplete};

// Rows per block when resume copies series.
constexpr std::size_t kCopyBlockRows = 65536;

std::string text(std::string_view s) { return std::string(s); }

std::string series_path(std::string_view series, std::string_view leaf) {
  return text(schema::kObservables) + "/" + text(series) + "/" + text(leaf);
}

std::string element_path(std::string_view element, std::string_view leaf) {
  return text(element) + "/" + text(leaf);
}

std::string shape_text(const std::vector<std::size_t>& shape) {
  std::string out = "[";
  for (std::size_t i = 0; i < shape.size(); ++i) {
    out += (i > 0 ? "," : "") + std::to_string(shape[i]);
  }
  return out + "]";
}

bool is_reserved(std::string_view key) {
  return std::find(kReservedAttributes.begin(), kReservedAttributes.end(), key) !=
         kReservedAttributes.end();
}

// 64-bit FNV-1a over the little-endian bytes of each value, so that the checksum does not
// depend on the host's byte order.
class Fnv1a {
 public:
  void add_bits(std::uint64_t bits) {
    for (int byte = 0; byte < 8; ++byte) {
      hash_ ^= (bits >> (8 * byte)) & 0xffu;
      hash_ *= 1099511628211ull;
    }
  }
  void add(double value) { add_bits(std::bit_cast<std::uint64_t>(value)); }
  void add(std::span<const double> values) {
    for (const double value : values) add(value);
  }
  std::uint64_t value() const { return hash_; }

 private:
  std::uint64_t hash_ = 14695981039346656037ull;
};

// A checkpoint as stored: with the number of series rows and snapshots in the file when it was
// written, which a resume keeps (all of them have steps <= c.step).
struct StoredCheckpoint {
  Checkpoint checkpoint;
  std::int64_t rows = 0;
  std::int64_t snapshots = 0;
};

std::uint64_t checksum_of(const StoredCheckpoint& stored) {
  const Checkpoint& c = stored.checkpoint;
  Fnv1a hash;
  hash.add_bits(static_cast<std::uint64_t>(c.step));
  hash.add_bits(static_cast<std::uint64_t>(stored.rows));
  hash.add_bits(static_cast<std::uint64_t>(stored.snapshots));
  hash.add(c.strain);
  hash.add(c.position);
  hash.add(c.box_lengths);
  hash.add(c.extra);
  return hash.value();
}

// An observable series and where its values sit in an appended row.
struct SeriesData {
  SeriesSpec spec;
  std::size_t offset = 0;
  h5::Dataset step;
  h5::Dataset value;
};

struct CheckpointSlot {
  h5::Dataset step;
  h5::Dataset rows;
  h5::Dataset snapshots;
  h5::Dataset strain;
  h5::Dataset position;
  h5::Dataset box_lengths;
  h5::Dataset extra;
  h5::Dataset checksum;
};

// The open datasets of a run file, shared by writer and reader.
struct Layout {
  std::vector<SeriesData> series;
  bool snapshots = false;
  h5::Dataset position_step;
  h5::Dataset position_value;
  h5::Dataset edges_step;
  h5::Dataset edges_value;
  h5::Dataset strain_step;
  h5::Dataset strain_value;
  std::array<CheckpointSlot, 2> slots;

  // Closes every dataset, reporting errors.
  void close() {
    for (SeriesData& s : series) {
      s.step.close();
      s.value.close();
    }
    for (h5::Dataset* d : {&position_step, &position_value, &edges_step, &edges_value, &strain_step,
                           &strain_value}) {
      if (d->valid()) d->close();
    }
    for (CheckpointSlot& slot : slots) {
      for (h5::Dataset* d : {&slot.step, &slot.rows, &slot.snapshots, &slot.strain, &slot.position,
                             &slot.box_lengths, &slot.extra, &slot.checksum}) {
        if (d->valid()) d->close();
      }
    }
  }
};

h5::Dataset require_dataset(const h5::Group& root, const std::string& path) {
  if (!root.exists(path)) {
    throw RunFileError(root.file_name() + ":" + path + ": dataset missing from the run file");
  }
  return root.open_dataset(path);
}

h5::Group require_group(const h5::Group& root, std::string_view path, std::string_view why) {
  if (!root.exists(path)) {
    throw RunFileError(root.file_name() + ":" + text(path) + ": group missing" +
                       (why.empty() ? "" : " (" + text(why) + ")"));
  }
  return root.open_group(path);
}

Layout open_layout(const h5::File& file, const std::vector<SeriesSpec>& series, bool snapshots) {
  const h5::Group root = file.root();
  Layout layout;
  std::size_t offset = 0;
  for (const SeriesSpec& spec : series) {
    SeriesData data;
    data.spec = spec;
    data.offset = offset;
    data.step = require_dataset(root, series_path(spec.name, schema::kStep));
    data.value = require_dataset(root, series_path(spec.name, schema::kValue));
    offset += spec.row_size();
    layout.series.push_back(std::move(data));
  }
  layout.snapshots = snapshots;
  if (snapshots) {
    layout.position_step = require_dataset(root, element_path(schema::kPosition, schema::kStep));
    layout.position_value = require_dataset(root, element_path(schema::kPosition, schema::kValue));
    layout.edges_step = require_dataset(root, element_path(schema::kBoxEdges, schema::kStep));
    layout.edges_value = require_dataset(root, element_path(schema::kBoxEdges, schema::kValue));
    layout.strain_step =
        require_dataset(root, element_path(schema::kBoxShearStrain, schema::kStep));
    layout.strain_value =
        require_dataset(root, element_path(schema::kBoxShearStrain, schema::kValue));
  }
  for (std::size_t i = 0; i < kSlotNames.size(); ++i) {
    const std::string slot = text(schema::kCheckpoint) + "/" + text(kSlotNames[i]) + "/";
    CheckpointSlot& s = layout.slots[i];
    s.step = require_dataset(root, slot + text(kSlotStep));
    s.rows = require_dataset(root, slot + text(kSlotRows));
    s.snapshots = require_dataset(root, slot + text(kSlotSnapshots));
    s.strain = require_dataset(root, slot + text(kSlotStrain));
    s.position = require_dataset(root, slot + text(kSlotPosition));
    s.box_lengths = require_dataset(root, slot + text(kSlotBoxLengths));
    s.extra = require_dataset(root, slot + text(kSlotExtra));
    s.checksum = require_dataset(root, slot + text(kSlotChecksum));
  }
  return layout;
}

void validate_header(const RunHeader& h) {
  auto fail = [](const std::string& why) { throw std::invalid_argument("run header: " + why); };
  if (h.dimension != 2 && h.dimension != 3) fail("dimension must be 2 or 3");
  if (h.species.size() != h.diameter.size()) {
    fail(std::to_string(h.diameter.size()) + " diameters but " + std::to_string(h.species.size()) +
         " species");
  }
  if (h.flush_every < 1) fail("flush_every must be at least 1");
  if (h.snapshots && h.diameter.empty()) fail("snapshots need at least one particle");
  std::vector<std::string_view> names;
  for (const SeriesSpec& s : h.series) {
    if (s.name.empty() || s.name == "." || s.name.find('/') != std::string::npos) {
      fail("series name '" + s.name + "' is not a valid HDF5 name");
    }
    if (std::find(names.begin(), names.end(), s.name) != names.end()) {
      fail("series '" + s.name + "' appears twice");
    }
    names.push_back(s.name);
    for (const std::size_t n : s.row_shape) {
      if (n == 0) fail("series '" + s.name + "' has a zero row dimension");
    }
  }
  std::vector<std::string_view> keys;
  for (const auto& [key, value] : h.settings) {
    if (key.empty()) fail("a setting has an empty key");
    if (std::find(keys.begin(), keys.end(), key) != keys.end()) {
      fail("setting '" + key + "' appears twice");
    }
    keys.push_back(key);
    if (!is_reserved(key)) continue;
    const auto* seed = std::get_if<std::int64_t>(&value);
    // The same seed, also when a seed above 2^63 came through int64 as a negative number.
    if (key == schema::kAttrSeed && seed != nullptr &&
        static_cast<std::uint64_t>(*seed) == h.seed) {
      continue;
    }
    fail("setting '" + key + "' collides with the /parameters attribute of that name");
  }
}

void set_setting(h5::Group& group, const std::string& key, const AttributeValue& value) {
  if (const auto* b = std::get_if<bool>(&value)) {
    group.set_bool_attribute(key, *b);
  } else if (const auto* i = std::get_if<std::int64_t>(&value)) {
    group.set_int64_attribute(key, *i);
  } else if (const auto* d = std::get_if<double>(&value)) {
    group.set_double_attribute(key, *d);
  } else {
    group.set_string_attribute(key, std::get<std::string>(value));
  }
}

h5::Type stored_type(SeriesType type) {
  return type == SeriesType::kFloat64 ? h5::Type::kFloat64 : h5::Type::kInt64;
}

// Creates every group, dataset and attribute of a run file (SWMR forbids creating any later)
// and writes the fixed data.
void create_layout(h5::File& file, const RunHeader& h) {
  h5::Group root = file.root();
  const std::size_t n = h.diameter.size();
  const std::size_t d = static_cast<std::size_t>(h.dimension);

  // H5MD 1.1 metadata.
  const std::array<std::int64_t, 2> version = {1, 1};
  root.create_group(schema::kH5md).set_int64_vector_attribute("version", version);
  root.create_group(kH5mdAuthor).set_string_attribute("name", h.author);
  h5::Group creator = root.create_group(kH5mdCreator);
  creator.set_string_attribute("name", kCreatorName);
  creator.set_string_attribute("version", yieldscale::kProgramVersion);

  h5::Group parameters = root.create_group(schema::kParameters);
  parameters.set_int64_attribute(schema::kAttrSchemaVersion, schema::kVersion);
  parameters.set_string_attribute(schema::kAttrProgramVersion, yieldscale::kProgramVersion);
  parameters.set_string_attribute(schema::kAttrGitRevision, yieldscale::kGitRevision);
  parameters.set_string_attribute(schema::kAttrRunId, h.run_id);
  parameters.set_uint64_attribute(schema::kAttrSeed, h.seed);
  parameters.set_string_attribute(schema::kAttrScene, h.scene_toml);
  for (const auto& [key, value] : h.settings) {
    if (!is_reserved(key)) set_setting(parameters, key, value);
  }
  parameters.set_int64_attribute(schema::kAttrComplete, 0);

  root.create_fixed_dataset(schema::kDiameter, h5::Type::kFloat64, {n}).write(h.diameter);
  root.create_fixed_dataset(schema::kSpecies, h5::Type::kInt32, {n})
      .write(std::span<const std::int32_t>(h.species));
  h5::Group box = root.create_group(schema::kBox);
  box.set_int64_attribute("dimension", h.dimension);
  box.set_string_vector_attribute("boundary", std::vector<std::string>(d, "periodic"));
  if (h.snapshots) {
    // One snapshot per chunk: each is written once and never rewritten.
    root.create_extendible_dataset(element_path(schema::kPosition, schema::kStep), h5::Type::kInt64,
                                   {}, 1);
    root.create_extendible_dataset(element_path(schema::kPosition, schema::kValue),
                                   h5::Type::kFloat64, {n, d}, 1);
    root.create_extendible_dataset(element_path(schema::kBoxEdges, schema::kStep), h5::Type::kInt64,
                                   {}, 1);
    root.create_extendible_dataset(element_path(schema::kBoxEdges, schema::kValue),
                                   h5::Type::kFloat64, {d, d}, 1);
    root.create_extendible_dataset(element_path(schema::kBoxShearStrain, schema::kStep),
                                   h5::Type::kInt64, {}, 1);
    root.create_extendible_dataset(element_path(schema::kBoxShearStrain, schema::kValue),
                                   h5::Type::kFloat64, {}, 1);
  }

  root.create_group(schema::kObservables);
  const auto chunk = static_cast<std::size_t>(h.flush_every);
  for (const SeriesSpec& s : h.series) {
    root.create_extendible_dataset(series_path(s.name, schema::kStep), h5::Type::kInt64, {}, chunk);
    root.create_extendible_dataset(series_path(s.name, schema::kValue), stored_type(s.type),
                                   s.row_shape, chunk);
  }

  h5::Group checkpoint = root.create_group(schema::kCheckpoint);
  checkpoint.set_int64_attribute(kAttrFlushEvery, h.flush_every);
  for (const std::string_view slot_name : kSlotNames) {
    h5::Group slot = checkpoint.create_group(slot_name);
    const std::array<std::int64_t, 1> empty = {-1};
    slot.create_fixed_dataset(kSlotStep, h5::Type::kInt64, {}).write(empty);
    slot.create_fixed_dataset(kSlotRows, h5::Type::kInt64, {});
    slot.create_fixed_dataset(kSlotSnapshots, h5::Type::kInt64, {});
    slot.create_fixed_dataset(kSlotStrain, h5::Type::kFloat64, {});
    slot.create_fixed_dataset(kSlotPosition, h5::Type::kFloat64, {n * d});
    slot.create_fixed_dataset(kSlotBoxLengths, h5::Type::kFloat64, {d});
    slot.create_fixed_dataset(kSlotExtra, h5::Type::kFloat64, {h.checkpoint_extra});
    slot.create_fixed_dataset(kSlotChecksum, h5::Type::kInt64, {});
  }
}

// Data first, flush, then the checksum that seals it, flush: a kill at any point leaves either
// the old valid contents, or contents whose checksum fails.
void write_slot(CheckpointSlot& slot, const StoredCheckpoint& stored, h5::File& file) {
  const Checkpoint& c = stored.checkpoint;
  const std::array<std::int64_t, 1> step = {c.step};
  const std::array<std::int64_t, 1> rows = {stored.rows};
  const std::array<std::int64_t, 1> snapshots = {stored.snapshots};
  const std::array<double, 1> strain = {c.strain};
  slot.step.write(step);
  slot.rows.write(rows);
  slot.snapshots.write(snapshots);
  slot.strain.write(strain);
  slot.position.write(c.position);
  slot.box_lengths.write(c.box_lengths);
  slot.extra.write(c.extra);
  file.flush();
  const std::array<std::int64_t, 1> checksum = {std::bit_cast<std::int64_t>(checksum_of(stored))};
  slot.checksum.write(checksum);
  file.flush();
}

// The slot's checkpoint if it holds one whose checksum verifies.
std::optional<StoredCheckpoint> read_slot(const CheckpointSlot& slot) {
  StoredCheckpoint stored;
  Checkpoint& c = stored.checkpoint;
  c.step = slot.step.read_int64().at(0);
  if (c.step < 0) return std::nullopt;
  stored.rows = slot.rows.read_int64().at(0);
  stored.snapshots = slot.snapshots.read_int64().at(0);
  c.strain = slot.strain.read_float64().at(0);
  c.position = slot.position.read_float64();
  c.box_lengths = slot.box_lengths.read_float64();
  c.extra = slot.extra.read_float64();
  const auto checksum = std::bit_cast<std::uint64_t>(slot.checksum.read_int64().at(0));
  if (checksum != checksum_of(stored)) return std::nullopt;
  return stored;
}

struct NewestCheckpoint {
  std::size_t slot = 0;
  StoredCheckpoint checkpoint;
  std::optional<StoredCheckpoint> older;  // the other slot, if valid
};

std::optional<NewestCheckpoint> newest_checkpoint(const Layout& layout) {
  std::array<std::optional<StoredCheckpoint>, 2> slots = {read_slot(layout.slots[0]),
                                                          read_slot(layout.slots[1])};
  if (!slots[0] && !slots[1]) return std::nullopt;
  std::size_t newest = 0;
  if (!slots[0] || (slots[1] && slots[1]->checkpoint.step > slots[0]->checkpoint.step)) {
    newest = 1;
  }
  NewestCheckpoint result;
  result.slot = newest;
  result.checkpoint = *slots[newest];
  result.older = slots[1 - newest];
  return result;
}

// True if `value` converts to int64 without change.
bool exact_int64(double value) {
  return value >= -9223372036854775808.0 && value < 9223372036854775808.0 &&
         std::trunc(value) == value;
}

std::size_t rows_of(h5::Dataset& step, h5::Dataset& value, bool refresh) {
  if (refresh) {
    step.refresh();
    value.refresh();
  }
  return std::min(step.rows(), value.rows());
}

void fsync_path(const fs::path& path, bool directory) {
  const int fd = ::open(path.c_str(), directory ? (O_RDONLY | O_DIRECTORY) : O_RDONLY);
  if (fd < 0) {
    throw RunFileError(path.string() + ": cannot open for fsync: " + std::strerror(errno));
  }
  const int status = ::fsync(fd);
  const int error = errno;
  ::close(fd);
  if (status != 0) throw RunFileError(path.string() + ": fsync: " + std::strerror(error));
}

// Copies the first `rows` rows of `src` to `dst`, checking that they exist and that their
// steps increase up to at most `last_step`. Returns the last step copied.
std::optional<std::int64_t> copy_series_prefix(const SeriesData& src, SeriesData& dst,
                                               std::size_t rows, std::int64_t last_step,
                                               std::size_t block_rows) {
  const std::size_t available = std::min(src.step.rows(), src.value.rows());
  if (available < rows) {
    throw RunFileError(src.value.where() + ": " + std::to_string(available) +
                       " rows, the checkpoint at step " + std::to_string(last_step) +
                       " was written after " + std::to_string(rows));
  }
  std::optional<std::int64_t> previous;
  for (std::size_t start = 0; start < rows; start += block_rows) {
    const std::size_t count = std::min(block_rows, rows - start);
    const std::vector<std::int64_t> steps = src.step.read_int64(start, count);
    for (std::size_t i = 0; i < count; ++i) {
      if ((previous && steps[i] <= *previous) || steps[i] > last_step) {
        throw RunFileError(src.step.where() + ": row " + std::to_string(start + i) + " has step " +
                           std::to_string(steps[i]) +
                           ", out of order or after the checkpoint's step " +
                           std::to_string(last_step));
      }
      previous = steps[i];
    }
    dst.step.append(steps);
    if (src.spec.type == SeriesType::kFloat64) {
      dst.value.append(src.value.read_float64(start, count));
    } else {
      dst.value.append(src.value.read_int64(start, count));
    }
  }
  return previous;
}

// Copies the first `count` snapshots, checking them as copy_series_prefix does.
std::optional<std::int64_t> copy_snapshots(const Layout& src, Layout& dst, std::size_t count,
                                           std::int64_t last_step) {
  const std::size_t available =
      std::min({src.position_step.rows(), src.position_value.rows(), src.edges_step.rows(),
                src.edges_value.rows(), src.strain_step.rows(), src.strain_value.rows()});
  if (available < count) {
    throw RunFileError(src.position_value.where() + ": " + std::to_string(available) +
                       " snapshots, the checkpoint at step " + std::to_string(last_step) +
                       " was written after " + std::to_string(count));
  }
  std::optional<std::int64_t> previous;
  for (std::size_t i = 0; i < count; ++i) {
    const std::vector<std::int64_t> step = src.position_step.read_int64(i, 1);
    if ((previous && step[0] <= *previous) || step[0] > last_step ||
        src.edges_step.read_int64(i, 1) != step || src.strain_step.read_int64(i, 1) != step) {
      throw RunFileError(src.position_step.where() + ": snapshot " + std::to_string(i) +
                         " has inconsistent steps");
    }
    previous = step[0];
    dst.position_value.append(src.position_value.read_float64(i, 1));
    dst.position_step.append(step);
    dst.edges_value.append(src.edges_value.read_float64(i, 1));
    dst.edges_step.append(step);
    dst.strain_value.append(src.strain_value.read_float64(i, 1));
    dst.strain_step.append(step);
  }
  return previous;
}

}  // namespace

std::size_t SeriesSpec::row_size() const {
  return std::accumulate(row_shape.begin(), row_shape.end(), std::size_t{1}, std::multiplies<>());
}

struct RunFileReader::Impl {
  fs::path path;
  h5::File file;
  Layout layout;
  bool live = false;  // SWMR read of an incomplete file: a writer may still be appending
  RunHeader header;
  bool complete = false;
  int schema_version = 0;
  std::string program_version;
  std::string git_revision;

  // Whether queries reload extents first. Only while this is the process's only handle of the
  // file: see h5/file.h on refreshing shared handles.
  bool refresh() const { return live && file.open_count() == 1; }

  SeriesData& series(std::string_view name) {
    for (SeriesData& s : layout.series) {
      if (s.spec.name == name) return s;
    }
    throw RunFileError(path.string() + ":" + text(schema::kObservables) + "/" + text(name) +
                       ": no such series in the run file");
  }

  std::size_t snapshot_rows() {
    if (!layout.snapshots) return 0;
    Layout& l = layout;
    const bool reload = refresh();
    return std::min({rows_of(l.position_step, l.position_value, reload),
                     rows_of(l.edges_step, l.edges_value, reload),
                     rows_of(l.strain_step, l.strain_value, reload)});
  }
};

// ---------------------------------------------------------------------------------------------
// RunFileWriter

struct RunFileWriter::Impl {
  fs::path path;
  RunHeader header;
  h5::File file;
  Layout layout;  // declared after `file`: its datasets close first
  std::size_t row_size = 0;
  std::vector<std::int64_t> pending_steps;
  std::vector<double> pending_values;
  std::size_t rows_in_file = 0;
  std::size_t snapshots_in_file = 0;
  std::optional<std::int64_t> last_step;
  std::optional<std::int64_t> last_snapshot_step;
  std::optional<std::int64_t> last_checkpoint_step;
  std::size_t next_slot = 0;
  bool finished = false;

  // Appends the buffered rows to every series (not flushed).
  void write_pending() {
    const std::size_t n = pending_steps.size();
    if (n == 0) return;
    std::vector<double> column;
    std::vector<std::int64_t> integers;
    for (SeriesData& s : layout.series) {
      const std::size_t k = s.spec.row_size();
      column.resize(n * k);
      for (std::size_t r = 0; r < n; ++r) {
        std::copy_n(pending_values.begin() + static_cast<std::ptrdiff_t>(r * row_size + s.offset),
                    k, column.begin() + static_cast<std::ptrdiff_t>(r * k));
      }
      if (s.spec.type == SeriesType::kFloat64) {
        s.value.append(column);
      } else {
        integers.resize(column.size());
        std::transform(column.begin(), column.end(), integers.begin(),
                       [](double v) { return static_cast<std::int64_t>(v); });
        s.value.append(integers);
      }
      s.step.append(pending_steps);
    }
    rows_in_file += n;
    pending_steps.clear();
    pending_values.clear();
  }

  std::string at() const { return path.string(); }
};

RunFileWriter::RunFileWriter(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
RunFileWriter::RunFileWriter(RunFileWriter&&) noexcept = default;
RunFileWriter& RunFileWriter::operator=(RunFileWriter&& other) noexcept {
  if (this != &other) {
    RunFileWriter discard(std::move(*this));  // flushes and closes the current file
    impl_ = std::move(other.impl_);
  }
  return *this;
}

RunFileWriter::~RunFileWriter() {
  if (!impl_ || impl_->finished || !impl_->file.valid()) return;
  try {
    impl_->write_pending();
    impl_->file.flush();
  } catch (...) {
    // A destructor cannot report; the file keeps what its last flush wrote.
  }
}

const fs::path& RunFileWriter::path() const { return impl_->path; }
const RunHeader& RunFileWriter::header() const { return impl_->header; }

RunFileWriter RunFileWriter::create(const fs::path& path, const RunHeader& header) {
  validate_header(header);
  if (fs::exists(path)) throw RunFileError(path.string() + ": exists; will not overwrite it");
  // The file is built under a temporary name and appears at `path` only with its whole layout
  // written and flushed, so that a writer killed while creating it never leaves a file at
  // `path` that is not a run file (a resume or re-run would have to refuse it).
  fs::path temporary = path;
  temporary += ".create.tmp";
  auto impl = std::make_unique<Impl>();
  impl->path = path;
  impl->header = header;
  std::error_code ignored;
  fs::remove(temporary, ignored);  // left by a writer killed while creating
  impl->file = h5::File::create(temporary);
  try {
    create_layout(impl->file, header);
    impl->file.start_swmr_write();
    impl->layout = open_layout(impl->file, header.series, header.snapshots);
    impl->file.flush();
    fsync_path(temporary, false);
    // link() fails if `path` appeared meanwhile: never replace another writer's file.
    if (::link(temporary.c_str(), path.c_str()) != 0) {
      const int error = errno;
      throw RunFileError(path.string() + (error == EEXIST ? ": exists; will not overwrite it"
                                                          : ": cannot create: " +
                                                                std::string(std::strerror(error))));
    }
    fs::remove(temporary);
    fsync_path(path.has_parent_path() ? path.parent_path() : fs::path("."), true);
  } catch (...) {
    impl.reset();
    fs::remove(temporary, ignored);  // a file this call created and never completed
    throw;
  }
  for (const SeriesSpec& s : header.series) impl->row_size += s.row_size();
  return RunFileWriter(std::move(impl));
}

RunFileWriter RunFileWriter::resume(const fs::path& path, Checkpoint* checkpoint) {
  fs::path temporary = path;
  temporary += ".resume.tmp";
  RunHeader header;
  NewestCheckpoint newest;
  std::optional<std::int64_t> last_row_step;
  std::optional<std::int64_t> last_snapshot_step;
  {
    const RunFileReader reader = RunFileReader::open(path, SchemaCheck::kStrict);
    if (reader.complete()) {
      throw RunFileError(path.string() + ": the run is complete; there is nothing to resume");
    }
    const Layout& src = reader.impl_->layout;
    std::optional<NewestCheckpoint> found = newest_checkpoint(src);
    if (!found) {
      throw RunFileError(path.string() + ": no valid checkpoint (" + text(schema::kCheckpoint) +
                         "/slot0 and slot1 are empty or fail their checksums)");
    }
    newest = std::move(*found);
    header = reader.header();
    const std::int64_t last = newest.checkpoint.checkpoint.step;
    const auto rows = static_cast<std::size_t>(newest.checkpoint.rows);

    std::error_code ignored;
    fs::remove(temporary, ignored);  // left by an earlier resume that did not finish
    try {
      h5::File out = h5::File::create(temporary);
      create_layout(out, header);
      Layout dst = open_layout(out, header.series, header.snapshots);
      const auto flush_every = static_cast<std::size_t>(header.flush_every);
      const std::size_t block =
          std::max<std::size_t>(1, kCopyBlockRows / flush_every) * flush_every;
      for (std::size_t i = 0; i < dst.series.size(); ++i) {
        last_row_step = copy_series_prefix(src.series[i], dst.series[i], rows, last, block);
      }
      if (header.snapshots) {
        last_snapshot_step =
            copy_snapshots(src, dst, static_cast<std::size_t>(newest.checkpoint.snapshots), last);
      }
      // Both slots as they were, so later checkpoints alternate exactly as without the crash.
      write_slot(dst.slots[newest.slot], newest.checkpoint, out);
      if (newest.older) write_slot(dst.slots[1 - newest.slot], *newest.older, out);
      dst.close();
      out.close();
    } catch (...) {
      fs::remove(temporary, ignored);
      throw;
    }
  }
  fsync_path(temporary, false);
  fs::rename(temporary, path);
  fsync_path(path.has_parent_path() ? path.parent_path() : fs::path("."), true);

  auto impl = std::make_unique<Impl>();
  impl->path = path;
  impl->header = header;
  impl->file = h5::File::open(path, h5::OpenMode::kReadWrite);
  impl->file.start_swmr_write();
  impl->layout = open_layout(impl->file, header.series, header.snapshots);
  for (const SeriesSpec& s : header.series) impl->row_size += s.row_size();
  const Checkpoint& resumed = newest.checkpoint.checkpoint;
  impl->rows_in_file = static_cast<std::size_t>(newest.checkpoint.rows);
  impl->snapshots_in_file = static_cast<std::size_t>(newest.checkpoint.snapshots);
  impl->last_step = std::max(last_row_step.value_or(resumed.step), resumed.step);
  impl->last_snapshot_step = last_snapshot_step;
  impl->last_checkpoint_step = resumed.step;
  impl->next_slot = 1 - newest.slot;
  if (checkpoint != nullptr) *checkpoint = resumed;
  return RunFileWriter(std::move(impl));
}

RunFileWriter::Impl& RunFileWriter::live(const char* call) {
  if (!impl_) {
    throw std::logic_error(std::string("RunFileWriter::") + call + " on a moved-from writer");
  }
  if (impl_->finished) {
    throw std::logic_error(std::string("RunFileWriter::") + call + " after finish() on " +
                           impl_->path.string());
  }
  return *impl_;
}

void RunFileWriter::append(std::int64_t step, std::span<const double> row) {
  Impl& w = live("append");
  if (row.size() != w.row_size) {
    throw std::invalid_argument(w.at() + ": append at step " + std::to_string(step) + ": " +
                                std::to_string(row.size()) + " values, the series take " +
                                std::to_string(w.row_size));
  }
  if (w.last_step && step <= *w.last_step) {
    throw std::invalid_argument(w.at() + ": append at step " + std::to_string(step) +
                                " after step " + std::to_string(*w.last_step));
  }
  for (const SeriesData& s : w.layout.series) {
    if (s.spec.type != SeriesType::kInt64) continue;
    for (std::size_t k = 0; k < s.spec.row_size(); ++k) {
      if (!exact_int64(row[s.offset + k])) {
        throw std::invalid_argument(w.at() + ": append at step " + std::to_string(step) +
                                    ": series '" + s.spec.name + "' is int64 but got " +
                                    std::to_string(row[s.offset + k]));
      }
    }
  }
  w.pending_steps.push_back(step);
  w.pending_values.insert(w.pending_values.end(), row.begin(), row.end());
  w.last_step = step;
  const auto flush_every = static_cast<std::size_t>(w.header.flush_every);
  if ((w.rows_in_file + w.pending_steps.size()) % flush_every == 0) {
    w.write_pending();
    w.file.flush();
  }
}

void RunFileWriter::snapshot(const Snapshot& s) {
  Impl& w = live("snapshot");
  const RunHeader& h = w.header;
  const auto d = static_cast<std::size_t>(h.dimension);
  const std::string at = w.at() + ": snapshot at step " + std::to_string(s.step) + ": ";
  if (!h.snapshots) throw std::invalid_argument(at + "the run header has snapshots = false");
  if (s.dimension != h.dimension) throw std::invalid_argument(at + "dimension differs");
  if (s.position.size() != h.diameter.size() * d) {
    throw std::invalid_argument(
        at + std::to_string(s.position.size()) +
        " position values, expected N d = " + std::to_string(h.diameter.size() * d));
  }
  if (s.box_lengths.size() != d) throw std::invalid_argument(at + "box_lengths must have d values");
  if (!s.diameter.empty() && s.diameter != h.diameter) {
    throw std::invalid_argument(at +
                                "diameters differ from the run header's (they are stored once)");
  }
  if (w.last_snapshot_step && s.step <= *w.last_snapshot_step) {
    throw std::invalid_argument(at + "steps must increase (last " +
                                std::to_string(*w.last_snapshot_step) + ")");
  }
  std::vector<double> edges(d * d, 0.0);
  for (std::size_t i = 0; i < d; ++i) edges[i * d + i] = s.box_lengths[i];
  edges[1 * d + 0] = s.offset;
  const std::array<std::int64_t, 1> step = {s.step};
  const std::array<double, 1> strain = {s.strain};
  w.layout.position_value.append(s.position);
  w.layout.position_step.append(step);
  w.layout.edges_value.append(edges);
  w.layout.edges_step.append(step);
  w.layout.strain_value.append(strain);
  w.layout.strain_step.append(step);
  w.file.flush();
  w.last_snapshot_step = s.step;
  ++w.snapshots_in_file;
}

void RunFileWriter::checkpoint(const Checkpoint& c) {
  Impl& w = live("checkpoint");
  const RunHeader& h = w.header;
  const auto d = static_cast<std::size_t>(h.dimension);
  const std::string at = w.at() + ": checkpoint at step " + std::to_string(c.step) + ": ";
  if (c.step < 0) throw std::invalid_argument(at + "step must be >= 0");
  if (w.last_step && c.step < *w.last_step) {
    throw std::invalid_argument(at + "rows up to step " + std::to_string(*w.last_step) +
                                " were appended; a resume would drop them");
  }
  if (w.last_snapshot_step && c.step < *w.last_snapshot_step) {
    throw std::invalid_argument(at + "a snapshot of step " + std::to_string(*w.last_snapshot_step) +
                                " was written; a resume would drop it");
  }
  if (w.last_checkpoint_step && c.step <= *w.last_checkpoint_step) {
    throw std::invalid_argument(at + "steps must increase (last " +
                                std::to_string(*w.last_checkpoint_step) + ")");
  }
  if (c.position.size() != h.diameter.size() * d) {
    throw std::invalid_argument(
        at + std::to_string(c.position.size()) +
        " position values, expected N d = " + std::to_string(h.diameter.size() * d));
  }
  if (c.box_lengths.size() != d) throw std::invalid_argument(at + "box_lengths must have d values");
  if (c.extra.size() != h.checkpoint_extra) {
    throw std::invalid_argument(at + std::to_string(c.extra.size()) +
                                " extra values, the header's checkpoint_extra is " +
                                std::to_string(h.checkpoint_extra));
  }
  w.write_pending();  // the checkpoint vouches for every row up to c.step: they go first
  const StoredCheckpoint stored = {c, static_cast<std::int64_t>(w.rows_in_file),
                                   static_cast<std::int64_t>(w.snapshots_in_file)};
  write_slot(w.layout.slots[w.next_slot], stored, w.file);
  w.next_slot = 1 - w.next_slot;
  w.last_checkpoint_step = c.step;
}

void RunFileWriter::finish() {
  Impl& w = live("finish");
  w.finished = true;  // no further calls, even if what follows fails
  w.write_pending();
  w.file.flush();
  w.layout.close();
  w.file.close();
  h5::File file = h5::File::open(w.path, h5::OpenMode::kReadWrite);
  {
    h5::Group parameters = file.root().open_group(schema::kParameters);
    parameters.set_int64_attribute(schema::kAttrComplete, 1);
    parameters.close();
  }
  file.close();
}

// ---------------------------------------------------------------------------------------------
// RunFileReader

namespace {

// NOTE: SWMR read first: it is the only mode that opens a file whose SWMR writer is running
// or was killed. A plain read-only open covers files in older formats (written by other
// tools), and ignoring the writer marks covers a writer killed inside finish().
h5::File open_for_reading(const fs::path& path) {
  try {
    return h5::File::open(path, h5::OpenMode::kSwmrRead);
  } catch (const h5::Error&) {
  }
  try {
    return h5::File::open(path, h5::OpenMode::kReadOnly);
  } catch (const h5::Error&) {
  }
  return h5::File::open(path, h5::OpenMode::kReadOnlyIgnoringWriterMarks);
}

void require_shape(const h5::Dataset& dataset, const std::vector<std::size_t>& expected,
                   bool any_rows) {
  const std::vector<std::size_t> shape = dataset.shape();
  bool ok = shape.size() == expected.size();
  for (std::size_t i = any_rows ? 1 : 0; ok && i < shape.size(); ++i) ok = shape[i] == expected[i];
  if (!ok) {
    std::string want = "[";
    for (std::size_t i = 0; i < expected.size(); ++i) {
      want += (i > 0 ? "," : "") +
              (any_rows && i == 0 ? std::string("*") : std::to_string(expected[i]));
    }
    throw RunFileError(dataset.where() + ": shape " + shape_text(shape) + ", expected " + want +
                       "]");
  }
}

AttributeValue read_setting(const h5::Group& parameters, const std::string& key) {
  switch (parameters.attribute_kind(key)) {
    case h5::AttributeKind::kBool:
      return parameters.read_bool_attribute(key);
    case h5::AttributeKind::kInt64:
    case h5::AttributeKind::kUInt64:  // throws if above the int64 range
      return parameters.read_int64_attribute(key);
    case h5::AttributeKind::kDouble:
      return parameters.read_double_attribute(key);
    case h5::AttributeKind::kString:
      return parameters.read_string_attribute(key);
    default:
      throw RunFileError(parameters.where() + ": attribute '" + key +
                         "' is not a scalar bool, integer, float or string setting");
  }
}

std::string require_string(const h5::Group& group, std::string_view name) {
  if (!group.has_attribute(name)) {
    throw RunFileError(group.where() + ": attribute '" + text(name) + "' missing");
  }
  return group.read_string_attribute(name);
}

std::int64_t require_int64(const h5::Group& group, std::string_view name) {
  if (!group.has_attribute(name)) {
    throw RunFileError(group.where() + ": attribute '" + text(name) + "' missing");
  }
  return group.read_int64_attribute(name);
}

}  // namespace

RunFileReader::RunFileReader(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
RunFileReader::RunFileReader(RunFileReader&&) noexcept = default;
RunFileReader& RunFileReader::operator=(RunFileReader&&) noexcept = default;
RunFileReader::~RunFileReader() = default;

RunFileReader RunFileReader::open(const fs::path& path, SchemaCheck check) {
  const std::string name = path.string();
  std::error_code error;
  if (!fs::exists(path, error)) throw RunFileError(name + ": no such file");
  if (fs::is_directory(path, error)) throw RunFileError(name + ": is a folder, not a run file");
  if (!h5::File::is_hdf5(path)) {
    throw RunFileError(name + ": not an HDF5 file (no HDF5 signature); not a run file");
  }
  auto impl = std::make_unique<Impl>();
  impl->path = path;
  impl->file = open_for_reading(path);
  const h5::Group root = impl->file.root();
  RunHeader& h = impl->header;

  const h5::Group parameters =
      require_group(root, schema::kParameters, "not a yieldscale run file");
  if (!parameters.has_attribute(schema::kAttrSchemaVersion)) {
    throw RunFileError(parameters.where() + ": attribute '" + text(schema::kAttrSchemaVersion) +
                       "' missing; not a yieldscale run file");
  }
  impl->schema_version =
      static_cast<int>(parameters.read_int64_attribute(schema::kAttrSchemaVersion));
  if (check == SchemaCheck::kStrict && impl->schema_version != schema::kVersion) {
    throw RunFileError(name + ": schema version " + std::to_string(impl->schema_version) +
                       ", this program reads version " + std::to_string(schema::kVersion));
  }
  impl->program_version = require_string(parameters, schema::kAttrProgramVersion);
  impl->git_revision = require_string(parameters, schema::kAttrGitRevision);
  h.run_id = require_string(parameters, schema::kAttrRunId);
  h.scene_toml = require_string(parameters, schema::kAttrScene);
  if (!parameters.has_attribute(schema::kAttrSeed)) {
    throw RunFileError(parameters.where() + ": attribute 'seed' missing");
  }
  h.seed = parameters.read_uint64_attribute(schema::kAttrSeed);
  impl->complete = require_int64(parameters, schema::kAttrComplete) != 0;
  impl->live = impl->file.mode() == h5::OpenMode::kSwmrRead && !impl->complete;
  for (const std::string& key : parameters.attribute_names()) {
    if (!is_reserved(key)) h.settings.emplace_back(key, read_setting(parameters, key));
  }
  h.author = require_string(require_group(root, kH5mdAuthor, "H5MD"), "name");

  const h5::Group box = require_group(root, schema::kBox, "");
  const std::int64_t dimension = require_int64(box, "dimension");
  if (dimension != 2 && dimension != 3) {
    throw RunFileError(box.where() + ": dimension " + std::to_string(dimension) +
                       ", expected 2 or 3");
  }
  h.dimension = static_cast<int>(dimension);
  const auto d = static_cast<std::size_t>(h.dimension);
  const h5::Dataset diameter = require_dataset(root, text(schema::kDiameter));
  if (diameter.shape().size() != 1) {
    throw RunFileError(diameter.where() + ": shape " + shape_text(diameter.shape()) +
                       ", expected [N]");
  }
  h.diameter = diameter.read_float64();
  const std::size_t n = h.diameter.size();
  const h5::Dataset species = require_dataset(root, text(schema::kSpecies));
  require_shape(species, {n}, false);
  const std::vector<std::int32_t> species_values = species.read_int32();
  h.species.assign(species_values.begin(), species_values.end());

  const h5::Group observables = require_group(root, schema::kObservables, "");
  for (const std::string& series_name : observables.child_names()) {
    const h5::Dataset value = require_dataset(root, series_path(series_name, schema::kValue));
    const h5::Dataset step = require_dataset(root, series_path(series_name, schema::kStep));
    if (step.shape().size() != 1) {
      throw RunFileError(step.where() + ": shape " + shape_text(step.shape()) + ", expected [T]");
    }
    const std::vector<std::size_t> shape = value.shape();
    if (shape.empty()) throw RunFileError(value.where() + ": scalar, expected [T, ...]");
    SeriesSpec spec;
    spec.name = series_name;
    spec.type = value.type() == h5::Type::kFloat64 ? SeriesType::kFloat64 : SeriesType::kInt64;
    spec.row_shape.assign(shape.begin() + 1, shape.end());
    h.series.push_back(std::move(spec));
  }
  const h5::Group checkpoint = require_group(root, schema::kCheckpoint, "");
  h.flush_every = static_cast<int>(require_int64(checkpoint, kAttrFlushEvery));
  h.snapshots = root.exists(schema::kPosition);

  impl->layout = open_layout(impl->file, h.series, h.snapshots);
  const Layout& l = impl->layout;
  if (h.snapshots) {
    require_shape(l.position_value, {0, n, d}, true);
    require_shape(l.edges_value, {0, d, d}, true);
    require_shape(l.strain_value, {0}, true);
  }
  for (const CheckpointSlot& slot : l.slots) {
    require_shape(slot.position, {n * d}, false);
    require_shape(slot.box_lengths, {d}, false);
    if (slot.extra.shape().size() != 1) {
      throw RunFileError(slot.extra.where() + ": shape " + shape_text(slot.extra.shape()) +
                         ", expected [checkpoint_extra]");
    }
  }
  h.checkpoint_extra = l.slots[0].extra.shape()[0];
  require_shape(l.slots[1].extra, {h.checkpoint_extra}, false);
  return RunFileReader(std::move(impl));
}

const fs::path& RunFileReader::path() const { return impl_->path; }
const RunHeader& RunFileReader::header() const { return impl_->header; }
bool RunFileReader::complete() const { return impl_->complete; }
int RunFileReader::schema_version() const { return impl_->schema_version; }
std::string RunFileReader::program_version() const { return impl_->program_version; }
std::string RunFileReader::git_revision() const { return impl_->git_revision; }

std::size_t RunFileReader::rows(std::string_view series) const {
  SeriesData& s = impl_->series(series);
  return rows_of(s.step, s.value, impl_->refresh());
}

std::vector<std::int64_t> RunFileReader::steps(std::string_view series) const {
  SeriesData& s = impl_->series(series);
  return s.step.read_int64(0, rows_of(s.step, s.value, impl_->refresh()));
}

std::vector<double> RunFileReader::read(std::string_view series, std::size_t start,
                                        std::size_t count) const {
  SeriesData& s = impl_->series(series);
  const std::size_t available = rows_of(s.step, s.value, impl_->refresh());
  if (start > available) {
    throw RunFileError(s.value.where() + ": read from row " + std::to_string(start) + ", only " +
                       std::to_string(available) + " rows");
  }
  return s.value.read_float64(start, std::min(count, available - start));
}

std::vector<std::int64_t> RunFileReader::snapshot_steps() const {
  const std::size_t n = impl_->snapshot_rows();
  if (n == 0) return {};
  return impl_->layout.position_step.read_int64(0, n);
}

Snapshot RunFileReader::read_snapshot(std::size_t index) const {
  const std::size_t n = impl_->snapshot_rows();
  const Layout& l = impl_->layout;
  if (index >= n) {
    throw RunFileError(impl_->path.string() + ":" + text(schema::kPosition) + ": snapshot " +
                       std::to_string(index) + " requested, " + std::to_string(n) + " stored");
  }
  const RunHeader& h = impl_->header;
  const auto d = static_cast<std::size_t>(h.dimension);
  Snapshot s;
  s.dimension = h.dimension;
  s.step = l.position_step.read_int64(index, 1).at(0);
  if (l.edges_step.read_int64(index, 1).at(0) != s.step ||
      l.strain_step.read_int64(index, 1).at(0) != s.step) {
    throw RunFileError(impl_->path.string() + ": snapshot " + std::to_string(index) +
                       ": position, box/edges and box/shear_strain disagree on the step");
  }
  s.strain = l.strain_value.read_float64(index, 1).at(0);
  const std::vector<double> edges = l.edges_value.read_float64(index, 1);
  s.box_lengths.resize(d);
  for (std::size_t i = 0; i < d; ++i) s.box_lengths[i] = edges[i * d + i];
  s.offset = edges[1 * d + 0];
  s.position = l.position_value.read_float64(index, 1);
  s.diameter = h.diameter;
  return s;
}

std::optional<Checkpoint> RunFileReader::checkpoint() const {
  std::optional<NewestCheckpoint> newest = newest_checkpoint(impl_->layout);
  if (!newest) return std::nullopt;
  return std::move(newest->checkpoint.checkpoint);
}

}  // namespace sim::io
