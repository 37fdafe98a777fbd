// The sample run of the run-file tests: header, rows, snapshots and checkpoints as pure
// functions of the step, a driver that writes a run with a fixed cadence, and a bit-for-bit
// comparison of two HDF5 files.
#pragma once

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <string>
#include <vector>

#include "h5/file.h"
#include "sim/io/run_file.h"
#include "tests/io/scratch.h"

namespace io_test {

inline constexpr std::size_t kParticles = 5;
inline constexpr std::size_t kExtra = 3;

// Three series of every kind: a float64 scalar, an int64 scalar and a float64 d x d tensor.
inline sim::io::RunHeader sample_header(int dimension = 2, int flush_every = 8,
                                        bool snapshots = true) {
  sim::io::RunHeader h;
  h.scene_toml =
      "dimension = " + std::to_string(dimension) + "\nN = 5\n[relax]\nmethod = \"fire\"\n";
  h.seed = 12345678901234567890ull;
  h.run_id = "0123456789abcdef";
  h.dimension = dimension;
  h.settings = {{"N", std::int64_t{5}},
                {"dimension", std::int64_t{dimension}},
                {"p_tilde", 1e-3},
                {"relax.method", std::string("fire")},
                {"record.snapshots", snapshots}};
  for (std::size_t i = 0; i < kParticles; ++i) {
    h.diameter.push_back(i % 2 == 0 ? 1.0 : 1.4);
    h.species.push_back(i % 2 == 0 ? 0 : 1);
  }
  const auto d = static_cast<std::size_t>(dimension);
  h.series = {{"shear_strain", sim::io::SeriesType::kFloat64, {}},
              {"relax_iterations", sim::io::SeriesType::kInt64, {}},
              {"stress_tensor", sim::io::SeriesType::kFloat64, {d, d}}};
  h.snapshots = snapshots;
  h.flush_every = flush_every;
  h.checkpoint_extra = kExtra;
  return h;
}

// Values with full mantissas, so that any lossy step would show.
inline double sample_value(std::int64_t step, std::size_t k) {
  const auto s = static_cast<double>(step);
  return std::sin(0.37 * s + static_cast<double>(k)) * 1e3 + s / 7.0;
}

inline std::vector<double> sample_row(const sim::io::RunHeader& h, std::int64_t step) {
  const auto d = static_cast<std::size_t>(h.dimension);
  std::vector<double> row = {1e-3 * static_cast<double>(step), static_cast<double>(3 * step + 1)};
  for (std::size_t k = 0; k < d * d; ++k) row.push_back(sample_value(step, k));
  return row;
}

inline sim::io::Snapshot sample_snapshot(const sim::io::RunHeader& h, std::int64_t step) {
  const auto d = static_cast<std::size_t>(h.dimension);
  sim::io::Snapshot s;
  s.dimension = h.dimension;
  s.step = step;
  s.strain = 1e-3 * static_cast<double>(step);
  s.box_lengths.assign(d, 4.25);
  s.box_lengths[1] = 4.5;
  s.offset = std::fmod(s.strain * 4.5, 4.25) - 0.1;
  for (std::size_t i = 0; i < kParticles * d; ++i)
    s.position.push_back(sample_value(step, i) / 300);
  s.diameter = h.diameter;
  return s;
}

inline sim::io::Checkpoint sample_checkpoint(const sim::io::RunHeader& h, std::int64_t step) {
  const auto d = static_cast<std::size_t>(h.dimension);
  sim::io::Checkpoint c;
  c.step = step;
  for (std::size_t i = 0; i < kParticles * d; ++i) c.position.push_back(sample_value(step, i + 7));
  c.box_lengths.assign(d, 4.25 + 1e-6 * static_cast<double>(step));
  c.strain = 1e-3 * static_cast<double>(step);
  for (std::size_t i = 0; i < kExtra; ++i) c.extra.push_back(sample_value(step, 100 + i));
  return c;
}

// When snapshots and checkpoints happen in the sample runs.
struct Cadence {
  std::int64_t snapshot_every = 5;
  std::int64_t checkpoint_every = 13;
};

// Writes steps [begin, end) the way a simulation would: row, then snapshot, then checkpoint.
inline void write_steps(sim::io::RunFileWriter& writer, std::int64_t begin, std::int64_t end,
                        Cadence cadence = {}) {
  const sim::io::RunHeader& h = writer.header();
  for (std::int64_t step = begin; step < end; ++step) {
    writer.append(step, sample_row(h, step));
    if (h.snapshots && step % cadence.snapshot_every == 0) {
      writer.snapshot(sample_snapshot(h, step));
    }
    if (step % cadence.checkpoint_every == cadence.checkpoint_every - 1) {
      writer.checkpoint(sample_checkpoint(h, step));
    }
  }
}

// Reads every number of a dataset as raw 64-bit patterns (doubles bit-cast), with its shape.
inline std::vector<std::uint64_t> raw_values(const h5::Dataset& dataset) {
  std::vector<std::uint64_t> out;
  if (dataset.type() == h5::Type::kFloat64) {
    for (const double v : dataset.read_float64()) {
      std::uint64_t bits = 0;
      std::memcpy(&bits, &v, sizeof bits);
      out.push_back(bits);
    }
  } else {
    for (const std::int64_t v : dataset.read_int64()) out.push_back(static_cast<std::uint64_t>(v));
  }
  return out;
}

inline void expect_same_attributes(const h5::Object& a, const h5::Object& b) {
  ASSERT_EQ(a.attribute_names(), b.attribute_names()) << a.where();
  for (const std::string& name : a.attribute_names()) {
    const h5::AttributeKind kind = a.attribute_kind(name);
    ASSERT_EQ(kind, b.attribute_kind(name)) << a.where() << " @" << name;
    switch (kind) {
      case h5::AttributeKind::kBool:
        EXPECT_EQ(a.read_bool_attribute(name), b.read_bool_attribute(name)) << name;
        break;
      case h5::AttributeKind::kInt64:
        EXPECT_EQ(a.read_int64_attribute(name), b.read_int64_attribute(name)) << name;
        break;
      case h5::AttributeKind::kUInt64:
        EXPECT_EQ(a.read_uint64_attribute(name), b.read_uint64_attribute(name)) << name;
        break;
      case h5::AttributeKind::kDouble: {
        const double x = a.read_double_attribute(name);
        const double y = b.read_double_attribute(name);
        EXPECT_EQ(std::memcmp(&x, &y, sizeof x), 0) << name;
        break;
      }
      case h5::AttributeKind::kString:
        EXPECT_EQ(a.read_string_attribute(name), b.read_string_attribute(name)) << name;
        break;
      case h5::AttributeKind::kInt64Vector:
        EXPECT_EQ(a.read_int64_vector_attribute(name), b.read_int64_vector_attribute(name));
        break;
      case h5::AttributeKind::kDoubleVector:
        EXPECT_EQ(a.read_double_vector_attribute(name), b.read_double_vector_attribute(name));
        break;
      case h5::AttributeKind::kStringVector:
        EXPECT_EQ(a.read_string_vector_attribute(name), b.read_string_vector_attribute(name));
        break;
      case h5::AttributeKind::kOther:
        ADD_FAILURE() << a.where() << " @" << name << ": unexpected attribute type";
        break;
    }
  }
}

// Same tree, same attributes, and every dataset holding the same bits in the same shape.
inline void expect_same_groups(const h5::Group& a, const h5::Group& b) {
  expect_same_attributes(a, b);
  ASSERT_EQ(a.child_names(), b.child_names()) << a.where();
  for (const std::string& name : a.child_names()) {
    ASSERT_EQ(a.is_group(name), b.is_group(name)) << a.where() << "/" << name;
    if (a.is_group(name)) {
      expect_same_groups(a.open_group(name), b.open_group(name));
      continue;
    }
    const h5::Dataset x = a.open_dataset(name);
    const h5::Dataset y = b.open_dataset(name);
    expect_same_attributes(x, y);
    ASSERT_EQ(x.shape(), y.shape()) << x.where();
    ASSERT_EQ(x.type(), y.type()) << x.where();
    EXPECT_EQ(raw_values(x), raw_values(y)) << x.where();
  }
}

inline void expect_same_files(const std::filesystem::path& a, const std::filesystem::path& b) {
  const h5::File x = h5::File::open(a, h5::OpenMode::kReadOnly);
  const h5::File y = h5::File::open(b, h5::OpenMode::kReadOnly);
  expect_same_groups(x.root(), y.root());
}

}  // namespace io_test
