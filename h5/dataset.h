// Dataset: an open HDF5 dataset of float64, int64 or int32 numbers, read and written whole or
// by rows.
//
// A "row" is one index along dimension 0; row_size() is the number of numbers per row (the
// product of the other dimensions). Extendible datasets (created by Group with an unlimited
// dimension 0) grow by append(); fixed datasets are written whole. Reads can take a hyperslab
// of rows [start, start + count), which is how long series are streamed chunk by chunk.
// Numbers cross the API row-major and flattened; HDF5 converts between the stored type and the
// memory type (int64 to double is exact below 2^53).
//
// Not here: strings or compound types, selections other than row ranges, multiple unlimited
// dimensions, and any buffering (every call goes to HDF5; batch rows yourself).
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <vector>

#include "h5/object.h"

namespace h5 {

// Stored number types (little-endian IEEE double, two's-complement integers).
enum class Type { kFloat64, kInt64, kInt32 };

// How a chunked dataset is stored: its chunk shape, the filter pipeline in the order the writer
// applies it (HDF5 filter ids: H5Z_FILTER_DEFLATE = 1, H5Z_FILTER_SHUFFLE = 2, ...) and the
// stored number's size and byte order.
struct ChunkLayout {
  std::vector<std::size_t> chunk_shape;
  std::vector<int> filters;
  std::size_t element_size = 0;  // bytes
  bool little_endian = true;
};

class Dataset : public Object {
 public:
  Dataset() = default;  // empty; valid() is false
  Dataset(Handle handle, std::string file_name, std::string path)
      : Object(std::move(handle), std::move(file_name), std::move(path)) {}

  // Current extent, e.g. {rows, d, d}. A SWMR reader sees the extent as of open or refresh().
  std::vector<std::size_t> shape() const;
  std::size_t rows() const;      // shape()[0]; a scalar dataset is one row
  std::size_t row_size() const;  // product of shape()[1..]
  // The stored type; throws for anything but float64, int64 and int32.
  Type type() const;
  // True if dimension 0 is unlimited.
  bool extendible() const;

  // SWMR readers: reload the dataset's metadata (extent, chunk index) the writer last flushed.
  // Only while the file has a single File handle in this process (see h5/file.h).
  void refresh();

  // Extends dimension 0 by values.size() / row_size() rows and writes them. Throws if the
  // dataset is not extendible or values.size() is not a multiple of row_size().
  void append(std::span<const double> values);
  void append(std::span<const std::int64_t> values);
  void append(std::span<const std::int32_t> values);

  // Writes the whole dataset; values.size() must equal the number of elements.
  void write(std::span<const double> values);
  void write(std::span<const std::int64_t> values);
  void write(std::span<const std::int32_t> values);

  // Reads rows [start, start + count), flattened; throws if the range exceeds rows().
  // Without arguments: the whole dataset. read_int64/read_int32 require an integer dataset.
  std::vector<double> read_float64() const;
  std::vector<double> read_float64(std::size_t start, std::size_t count) const;
  std::vector<std::int64_t> read_int64() const;
  std::vector<std::int64_t> read_int64(std::size_t start, std::size_t count) const;
  std::vector<std::int32_t> read_int32() const;
  std::vector<std::int32_t> read_int32(std::size_t start, std::size_t count) const;

  // Chunked storage, for readers that decode chunks themselves (HDF5 runs filters inside its
  // calls, one thread at a time; a chunk's stored bytes can be decoded on any thread).
  // The layout, or std::nullopt for contiguous or compact storage.
  std::optional<ChunkLayout> chunk_layout() const;
  // The stored, still filtered bytes of the chunk whose first row is `first_row` (a multiple of
  // chunk_shape[0], below rows()). *filter_mask receives the chunk's filter mask: bit i set means
  // filter i was not applied to this chunk. A chunk never written returns no bytes (it reads as
  // fill values).
  std::vector<unsigned char> read_chunk(std::size_t first_row, std::uint32_t* filter_mask) const;

 private:
  void append_raw(hid_t memory_type, const void* data, std::size_t n);
  void write_raw(hid_t memory_type, const void* data, std::size_t n);
  // Reads `count` rows from `start` into `out`, which holds count * row_size() numbers.
  void read_raw(hid_t memory_type, void* out, std::size_t start, std::size_t count) const;
  void require_integer(const char* call) const;
};

}  // namespace h5
