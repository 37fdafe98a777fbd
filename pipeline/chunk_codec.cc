#include "pipeline/chunk_codec.h"

#include <zlib.h>

#include <cstring>
#include <limits>

namespace pipeline {
namespace {

bool inflate_all(std::span<const unsigned char> in, std::span<unsigned char> out,
                 std::string& error) {
  if (in.size() > std::numeric_limits<uInt>::max() ||
      out.size() > std::numeric_limits<uInt>::max()) {
    error = "chunk larger than 4 GiB";
    return false;
  }
  z_stream stream{};
  if (inflateInit(&stream) != Z_OK) {
    error = "inflateInit failed";
    return false;
  }
  stream.next_in = const_cast<Bytef*>(in.data());
  stream.avail_in = static_cast<uInt>(in.size());
  stream.next_out = out.data();
  stream.avail_out = static_cast<uInt>(out.size());
  const int status = inflate(&stream, Z_FINISH);
  const std::size_t produced = out.size() - stream.avail_out;
  inflateEnd(&stream);
  if (status != Z_STREAM_END || produced != out.size()) {
    error = status == Z_DATA_ERROR ? "deflate data are corrupt"
                                   : "deflate data decode to " + std::to_string(produced) +
                                         " bytes, expected " + std::to_string(out.size());
    return false;
  }
  return true;
}

// HDF5's shuffle stores byte b of every element in plane b: in[b * n + e] = element e, byte b.
// Trailing bytes that do not fill an element are stored unshuffled.
void unshuffle(std::span<const unsigned char> in, std::size_t element_size,
               std::span<unsigned char> out) {
  const std::size_t n = in.size() / element_size;
  if (element_size == 8) {
    const unsigned char* plane[8];
    for (std::size_t b = 0; b < 8; ++b) plane[b] = in.data() + b * n;
    unsigned char* o = out.data();
    for (std::size_t e = 0; e < n; ++e) {
      for (std::size_t b = 0; b < 8; ++b) o[8 * e + b] = plane[b][e];
    }
  } else {
    for (std::size_t b = 0; b < element_size; ++b) {
      for (std::size_t e = 0; e < n; ++e) out[e * element_size + b] = in[b * n + e];
    }
  }
  const std::size_t tail = in.size() - n * element_size;
  if (tail > 0) std::memcpy(out.data() + n * element_size, in.data() + n * element_size, tail);
}

}  // namespace

bool decodable(std::span<const int> filters) {
  if (filters.size() > 2) return false;
  if (filters.size() == 2) return filters[0] == kFilterShuffle && filters[1] == kFilterDeflate;
  return filters.empty() || filters[0] == kFilterShuffle || filters[0] == kFilterDeflate;
}

bool decode_chunk(std::span<const unsigned char> stored, std::span<const int> filters,
                  std::uint32_t filter_mask, std::size_t element_size, std::span<unsigned char> out,
                  std::vector<unsigned char>& scratch, std::string& error) {
  if (!decodable(filters) || element_size == 0) {
    error = "unsupported filter pipeline";
    return false;
  }
  // Filters are undone in reverse order: deflate first, then shuffle.
  bool shuffled = false;
  bool deflated = false;
  for (std::size_t i = 0; i < filters.size(); ++i) {
    if ((filter_mask >> i) & 1u) continue;  // skipped for this chunk
    shuffled = shuffled || filters[i] == kFilterShuffle;
    deflated = deflated || filters[i] == kFilterDeflate;
  }
  std::span<const unsigned char> plain = stored;
  if (deflated) {
    if (!shuffled) return inflate_all(stored, out, error);
    scratch.resize(out.size());
    if (!inflate_all(stored, scratch, error)) return false;
    plain = scratch;
  }
  if (plain.size() != out.size()) {
    error = "chunk holds " + std::to_string(plain.size()) + " bytes, expected " +
            std::to_string(out.size());
    return false;
  }
  if (shuffled) {
    unshuffle(plain, element_size, out);
  } else {
    std::memcpy(out.data(), plain.data(), out.size());
  }
  return true;
}

}  // namespace pipeline
