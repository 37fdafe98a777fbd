// Decoding of HDF5 chunks stored with the shuffle and deflate filters, outside the HDF5 library.
//
// HDF5 applies a dataset's filters inside its calls, under the library's global lock, so
// readers on several threads decompress one at a time. Reading a chunk's stored bytes (a short
// call) and decoding them here lets threads decompress in parallel. Supported pipelines, in the
// writer's order: none, deflate, shuffle, shuffle + deflate (what h5::Group writes); anything
// else is left to HDF5.
//
// Not here: reading the bytes (h5::Dataset), or any other filter (szip, fletcher32, ...).
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

namespace pipeline {

// HDF5 filter identifiers (H5Zpublic.h).
inline constexpr int kFilterDeflate = 1;
inline constexpr int kFilterShuffle = 2;

// Whether decode_chunk() handles a pipeline of these filter ids, in the writer's order.
bool decodable(std::span<const int> filters);

// Decodes one stored chunk into `out`, which must hold exactly the chunk's decoded size
// (elements x element_size). Filter i of the pipeline was skipped for this chunk when bit i of
// filter_mask is set (HDF5's per-chunk mask). Returns false, with `error` set, if the bytes do
// not decode to exactly out.size() bytes.
bool decode_chunk(std::span<const unsigned char> stored, std::span<const int> filters,
                  std::uint32_t filter_mask, std::size_t element_size, std::span<unsigned char> out,
                  std::vector<unsigned char>& scratch, std::string& error);

}  // namespace pipeline
