// Group: an open HDF5 group; creates and opens child groups and datasets.
//
// Names may be relative to the group ("box/edges") or absolute ("/particles/all"); creating a
// nested path creates the missing intermediate groups. Every group and dataset created here
// tracks the creation order of its links and attributes, so readers list children and
// attributes in the order the writer made them.
//
// Dataset layouts:
//   - extendible: shape [0, row_shape...] growing along dimension 0 (Dataset::append), chunked
//     [chunk_rows, row_shape...], with shuffle + deflate unless deflate_level is 0;
//   - fixed: contiguous, its file space allocated at creation and filled with zeros, so later
//     writes overwrite in place (no allocation, which matters after SWMR write has started).
//
// Not here: links other than hard links, deleting objects, or committed datatypes.
#pragma once

#include <cstddef>
#include <string>
#include <string_view>
#include <vector>

#include "h5/dataset.h"
#include "h5/object.h"

namespace h5 {

inline constexpr int kDefaultDeflateLevel = 4;

class Group : public Object {
 public:
  Group() = default;  // empty; valid() is false
  Group(Handle handle, std::string file_name, std::string path)
      : Object(std::move(handle), std::move(file_name), std::move(path)) {}

  // Throws if the group exists.
  Group create_group(std::string_view name);
  // Throws h5::Error naming the missing path.
  Group open_group(std::string_view name) const;
  // True if every component of the path exists (a missing intermediate is not an error).
  bool exists(std::string_view name) const;
  // Whether `name` exists and is a group, or a dataset.
  bool is_group(std::string_view name) const;
  bool is_dataset(std::string_view name) const;
  // Names of the links in this group, in creation order when tracked, else by name.
  std::vector<std::string> child_names() const;

  // Extendible dataset of shape [0, row_shape...]; row_shape {} makes rows of single numbers.
  // chunk_rows > 0, every row_shape entry > 0, deflate_level in [0, 9].
  Dataset create_extendible_dataset(std::string_view name, Type type,
                                    const std::vector<std::size_t>& row_shape,
                                    std::size_t chunk_rows,
                                    int deflate_level = kDefaultDeflateLevel);
  // Fixed dataset of `shape` (entries may be 0).
  Dataset create_fixed_dataset(std::string_view name, Type type,
                               const std::vector<std::size_t>& shape);
  // Throws h5::Error naming the missing path.
  Dataset open_dataset(std::string_view name) const;

 private:
  // H5I_GROUP, H5I_DATASET, ... for an existing object; H5I_BADID if `name` does not exist.
  H5I_type_t object_type(std::string_view name) const;
  // Creates the groups along `name` before its last component that do not exist yet.
  void create_missing_parents(std::string_view name);
};

}  // namespace h5
