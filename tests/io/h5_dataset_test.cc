// h5::File, h5::Group and h5::Dataset: creating, appending, reading whole and by row ranges,
// and the errors for misuse.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cstdint>
#include <numeric>
#include <string>
#include <vector>

#include "h5/file.h"
#include "tests/io/scratch.h"

namespace {

using ::testing::HasSubstr;

class H5Dataset : public ::testing::Test {
 protected:
  io_test::TempDir dir_;
  std::filesystem::path path_ = dir_ / "data.h5";
};

std::vector<double> ramp(std::size_t n, double scale) {
  std::vector<double> v(n);
  for (std::size_t i = 0; i < n; ++i) v[i] = scale * static_cast<double>(i) + 1.0 / 3.0;
  return v;
}

TEST_F(H5Dataset, CreateIsExclusive) {
  h5::File::create(path_).close();
  EXPECT_THROW(h5::File::create(path_), h5::Error);
}

TEST_F(H5Dataset, NestedGroupsAndCreationOrder) {
  {
    h5::File file = h5::File::create(path_);
    h5::Group root = file.root();
    root.create_group("/particles/all/box");
    h5::Group observables = root.create_group("observables");
    for (const char* name : {"zeta", "alpha", "mid"}) observables.create_group(name);
    EXPECT_THROW(root.create_group("observables"), h5::Error);
  }
  const h5::File file = h5::File::open(path_, h5::OpenMode::kReadOnly);
  const h5::Group root = file.root();
  EXPECT_TRUE(root.exists("/particles/all/box"));
  EXPECT_TRUE(root.is_group("particles/all"));
  EXPECT_FALSE(root.exists("/particles/none/box"));  // missing intermediate: false, no throw
  EXPECT_EQ(root.open_group("observables").child_names(),
            (std::vector<std::string>{"zeta", "alpha", "mid"}));
  EXPECT_EQ(root.open_group("particles").open_group("all").path(), "/particles/all");
  try {
    root.open_group("/particles/all/position");
    FAIL();
  } catch (const h5::Error& e) {
    EXPECT_THAT(e.what(), HasSubstr(path_.string() + ":/particles/all/position"));
    EXPECT_THAT(e.what(), HasSubstr("no such group"));
  }
}

TEST_F(H5Dataset, AppendAndReadEveryTypeAndRank) {
  const std::vector<double> scalars = ramp(10, 0.5);
  const std::vector<double> matrices = ramp(6 * 2 * 3, -1.25);
  std::vector<std::int64_t> steps(10);
  std::iota(steps.begin(), steps.end(), std::int64_t{-3});
  const std::vector<std::int32_t> pairs = {1, 2, 3, 4, -5, 6};
  {
    h5::File file = h5::File::create(path_);
    h5::Group root = file.root();
    h5::Dataset a = root.create_extendible_dataset("s/value", h5::Type::kFloat64, {}, 4);
    h5::Dataset b = root.create_extendible_dataset("t/value", h5::Type::kFloat64, {2, 3}, 4);
    h5::Dataset c = root.create_extendible_dataset("s/step", h5::Type::kInt64, {}, 4, 0);
    h5::Dataset e = root.create_extendible_dataset("p", h5::Type::kInt32, {2}, 2);
    a.append(std::span<const double>(scalars).first(3));
    a.append(std::span<const double>(scalars).subspan(3));
    b.append(matrices);
    c.append(steps);
    e.append(pairs);
    EXPECT_THROW(b.append(std::span<const double>(matrices).first(5)), h5::Error);
  }
  const h5::File file = h5::File::open(path_, h5::OpenMode::kReadOnly);
  const h5::Group root = file.root();
  const h5::Dataset a = root.open_dataset("s/value");
  const h5::Dataset b = root.open_dataset("/t/value");
  EXPECT_EQ(a.shape(), (std::vector<std::size_t>{10}));
  EXPECT_EQ(b.shape(), (std::vector<std::size_t>{6, 2, 3}));
  EXPECT_EQ(b.row_size(), 6u);
  EXPECT_TRUE(b.extendible());
  EXPECT_EQ(a.type(), h5::Type::kFloat64);
  EXPECT_EQ(root.open_dataset("s/step").type(), h5::Type::kInt64);
  EXPECT_EQ(root.open_dataset("p").type(), h5::Type::kInt32);
  EXPECT_EQ(a.read_float64(), scalars);
  EXPECT_EQ(b.read_float64(), matrices);
  EXPECT_EQ(root.open_dataset("s/step").read_int64(), steps);
  EXPECT_EQ(root.open_dataset("p").read_int32(), pairs);
  // Integers read as doubles exactly; doubles are not read as integers.
  EXPECT_EQ(root.open_dataset("p").read_float64(), (std::vector<double>{1, 2, 3, 4, -5, 6}));
  EXPECT_THROW(a.read_int64(), h5::Error);
}

TEST_F(H5Dataset, RowRangesAcrossChunkBoundariesEqualWholeReads) {
  constexpr std::size_t kChunk = 16;
  constexpr std::size_t kRows = 5 * kChunk + 3;
  const std::vector<double> values = ramp(kRows * 4, 0.125);
  {
    h5::File file = h5::File::create(path_);
    h5::Dataset d = file.root().create_extendible_dataset("v", h5::Type::kFloat64, {2, 2}, kChunk);
    // Appended in uneven pieces, so that chunks are written partially and then completed.
    std::size_t row = 0;
    for (const std::size_t piece : {1u, 15u, 17u, 30u, 20u}) {
      d.append(std::span<const double>(values).subspan(row * 4, piece * 4));
      row += piece;
    }
    ASSERT_EQ(row, kRows);
  }
  const h5::File file = h5::File::open(path_, h5::OpenMode::kReadOnly);
  const h5::Dataset d = file.root().open_dataset("v");
  ASSERT_EQ(d.read_float64(), values);
  for (const std::size_t block : {1u, 7u, 15u, 16u, 17u, 32u, 83u}) {
    std::vector<double> joined;
    for (std::size_t start = 0; start < kRows; start += block) {
      const std::vector<double> part = d.read_float64(start, std::min(block, kRows - start));
      joined.insert(joined.end(), part.begin(), part.end());
    }
    EXPECT_EQ(joined, values) << "block " << block;
  }
  for (const std::size_t start : {kChunk - 1, kChunk, 2 * kChunk - 1, kRows - 1}) {
    const std::vector<double> part = d.read_float64(start, 2 > kRows - start ? 1 : 2);
    EXPECT_EQ(part, std::vector<double>(values.begin() + static_cast<std::ptrdiff_t>(start * 4),
                                        values.begin() + static_cast<std::ptrdiff_t>(
                                                             (start + part.size() / 4) * 4)));
  }
  EXPECT_TRUE(d.read_float64(kRows, 0).empty());
  try {
    d.read_float64(kRows - 1, 2);
    FAIL();
  } catch (const h5::Error& e) {
    EXPECT_THAT(e.what(), HasSubstr(path_.string() + ":/v"));
    EXPECT_THAT(e.what(), HasSubstr("out of range"));
  }
}

TEST_F(H5Dataset, FixedDatasetsOverwriteInPlace) {
  {
    h5::File file = h5::File::create(path_);
    h5::Group root = file.root();
    h5::Dataset x = root.create_fixed_dataset("slot/position", h5::Type::kFloat64, {6});
    h5::Dataset s = root.create_fixed_dataset("slot/step", h5::Type::kInt64, {});
    h5::Dataset none = root.create_fixed_dataset("slot/extra", h5::Type::kFloat64, {0});
    EXPECT_EQ(x.read_float64(), std::vector<double>(6, 0.0));  // zero-filled at creation
    x.write(ramp(6, 2.0));
    x.write(ramp(6, 3.0));
    const std::array<std::int64_t, 1> step = {77};
    s.write(step);
    none.write(std::span<const double>());
    EXPECT_THROW(x.write(ramp(5, 1.0)), h5::Error);
    EXPECT_THROW(x.append(ramp(6, 1.0)), h5::Error);
  }
  const h5::File file = h5::File::open(path_, h5::OpenMode::kReadOnly);
  const h5::Group root = file.root();
  EXPECT_EQ(root.open_dataset("slot/position").read_float64(), ramp(6, 3.0));
  EXPECT_EQ(root.open_dataset("slot/step").read_int64(), (std::vector<std::int64_t>{77}));
  EXPECT_EQ(root.open_dataset("slot/step").shape(), std::vector<std::size_t>{});
  EXPECT_TRUE(root.open_dataset("slot/extra").read_float64().empty());
  EXPECT_FALSE(root.open_dataset("slot/position").extendible());
}

TEST_F(H5Dataset, OpenErrorsNameTheObject) {
  {
    h5::File file = h5::File::create(path_);
    file.root().create_group("observables/pressure");
  }
  const h5::File file = h5::File::open(path_, h5::OpenMode::kReadOnly);
  try {
    file.root().open_dataset("/observables/pressure/value");
    FAIL();
  } catch (const h5::Error& e) {
    EXPECT_THAT(e.what(), HasSubstr(path_.string() + ":/observables/pressure/value"));
    EXPECT_THAT(e.what(), HasSubstr("no such dataset"));
  }
  EXPECT_THROW(file.root().open_dataset("/observables/pressure"), h5::Error);  // a group
}

TEST_F(H5Dataset, SwmrWriteThenSwmrRead) {
  {
    h5::File file = h5::File::create(path_);
    h5::Dataset d = file.root().create_extendible_dataset("v", h5::Type::kFloat64, {}, 8);
    file.start_swmr_write();
    d.append(ramp(20, 1.0));
    file.flush();
  }
  h5::File file = h5::File::open(path_, h5::OpenMode::kSwmrRead);
  h5::Dataset d = file.root().open_dataset("v");
  d.refresh();
  EXPECT_EQ(d.read_float64(), ramp(20, 1.0));
}

}  // namespace
