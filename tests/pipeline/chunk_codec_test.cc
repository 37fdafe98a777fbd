// Chunks decoded outside HDF5 (chunk_codec.h on h5::Dataset::read_chunk) equal HDF5's reads.
#include "pipeline/chunk_codec.h"

#include <gtest/gtest.h>
#include <zlib.h>

#include <cstring>
#include <mutex>

#include "h5/file.h"
#include "pipeline/run_reader.h"
#include "tests/pipeline/test_paths.h"

namespace pipeline {
namespace {

// Decodes every chunk of `d` and compares with HDF5's own reading, byte for byte.
template <typename T>
void expect_chunks_decode_like_hdf5(const h5::Dataset& d, const std::vector<T>& expected) {
  const std::optional<h5::ChunkLayout> layout = d.chunk_layout();
  ASSERT_TRUE(layout.has_value());
  const std::size_t rows = layout->chunk_shape[0];
  std::vector<unsigned char> plain(rows * sizeof(T));
  std::vector<unsigned char> scratch;
  for (std::size_t first = 0; first < d.rows(); first += rows) {
    std::uint32_t mask = 0;
    const std::vector<unsigned char> stored = d.read_chunk(first, &mask);
    EXPECT_EQ(mask, 0u);
    std::string error;
    ASSERT_TRUE(decode_chunk(stored, layout->filters, mask, sizeof(T), plain, scratch, error))
        << error;
    const std::size_t valid = std::min(rows, d.rows() - first);
    EXPECT_EQ(std::memcmp(plain.data(), expected.data() + first, valid * sizeof(T)), 0) << first;
  }
}

TEST(ChunkCodec, DecodesShuffledDeflatedChunksOfEveryType) {
  testing::TempDir dir;
  const std::lock_guard<std::mutex> lock(hdf5_mutex());
  h5::File file = h5::File::create(dir / "chunks.h5");
  h5::Group root = file.root();
  std::vector<double> doubles;
  std::vector<std::int64_t> longs;
  std::vector<std::int32_t> ints;
  for (int i = 0; i < 250; ++i) {  // two whole chunks of 100 rows and a partial one
    doubles.push_back(0.001 * i * i - 3.0);
    longs.push_back(static_cast<std::int64_t>(i) * 1000003 - 7);
    ints.push_back(-i);
  }
  h5::Dataset d = root.create_extendible_dataset("doubles", h5::Type::kFloat64, {}, 100);
  d.append(std::span<const double>(doubles));
  h5::Dataset l = root.create_extendible_dataset("longs", h5::Type::kInt64, {}, 100);
  l.append(std::span<const std::int64_t>(longs));
  h5::Dataset n = root.create_extendible_dataset("ints", h5::Type::kInt32, {}, 100);
  n.append(std::span<const std::int32_t>(ints));
  h5::Dataset plain = root.create_extendible_dataset("plain", h5::Type::kFloat64, {}, 64, 0);
  plain.append(std::span<const double>(doubles));

  const h5::ChunkLayout layout = *d.chunk_layout();
  EXPECT_EQ(layout.chunk_shape, (std::vector<std::size_t>{100}));
  EXPECT_EQ(layout.filters, (std::vector<int>{kFilterShuffle, kFilterDeflate}));
  EXPECT_EQ(layout.element_size, 8u);
  EXPECT_TRUE(layout.little_endian);
  EXPECT_TRUE(plain.chunk_layout()->filters.empty());
  expect_chunks_decode_like_hdf5(d, doubles);
  expect_chunks_decode_like_hdf5(l, longs);
  expect_chunks_decode_like_hdf5(n, ints);
  expect_chunks_decode_like_hdf5(plain, doubles);
  h5::Dataset fixed = root.create_fixed_dataset("fixed", h5::Type::kFloat64, {3});
  EXPECT_FALSE(fixed.chunk_layout().has_value());
}

TEST(ChunkCodec, RejectsDamagedAndUnsupportedChunks) {
  std::vector<unsigned char> raw(800);
  for (std::size_t i = 0; i < raw.size(); ++i) raw[i] = static_cast<unsigned char>(i * 7);
  std::vector<unsigned char> packed(compressBound(raw.size()));
  uLongf size = packed.size();
  ASSERT_EQ(compress(packed.data(), &size, raw.data(), raw.size()), Z_OK);
  packed.resize(size);
  const std::vector<int> deflate = {kFilterDeflate};
  std::vector<unsigned char> out(800);
  std::vector<unsigned char> scratch;
  std::string error;
  ASSERT_TRUE(decode_chunk(packed, deflate, 0, 8, out, scratch, error)) << error;
  EXPECT_EQ(out, raw);
  // A filter skipped for this chunk (mask bit 0): the bytes are stored as they are.
  ASSERT_TRUE(decode_chunk(raw, deflate, 1u, 8, out, scratch, error));
  EXPECT_EQ(out, raw);
  std::vector<unsigned char> damaged = packed;
  damaged[damaged.size() / 2] ^= 0xFF;
  damaged[damaged.size() / 2 + 1] ^= 0xFF;
  EXPECT_FALSE(decode_chunk(damaged, deflate, 0, 8, out, scratch, error));
  EXPECT_FALSE(error.empty());
  std::vector<unsigned char> too_small(400);
  EXPECT_FALSE(decode_chunk(packed, deflate, 0, 8, too_small, scratch, error));
  EXPECT_FALSE(decodable(std::vector<int>{32001}));                           // blosc
  EXPECT_FALSE(decodable(std::vector<int>{kFilterDeflate, kFilterShuffle}));  // wrong order
  EXPECT_TRUE(decodable(std::vector<int>{}));
}

}  // namespace
}  // namespace pipeline
