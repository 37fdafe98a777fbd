#include "h5/group.h"

namespace h5 {
namespace {

constexpr unsigned kTrackOrder = H5P_CRT_ORDER_TRACKED | H5P_CRT_ORDER_INDEXED;

hid_t file_type(Type type) {
  switch (type) {
    case Type::kFloat64:
      return H5T_IEEE_F64LE;
    case Type::kInt64:
      return H5T_STD_I64LE;
    case Type::kInt32:
      return H5T_STD_I32LE;
  }
  return H5T_IEEE_F64LE;
}

// Prefixes of a path, one per component: "a/b/c" -> "a", "a/b", "a/b/c" (a leading '/' kept).
std::vector<std::string> prefixes(std::string_view name) {
  std::vector<std::string> result;
  std::string prefix = !name.empty() && name.front() == '/' ? "/" : "";
  std::size_t begin = 0;
  while (begin <= name.size()) {
    std::size_t end = name.find('/', begin);
    if (end == std::string_view::npos) end = name.size();
    if (end > begin) {
      if (!prefix.empty() && prefix.back() != '/') prefix += '/';
      prefix += name.substr(begin, end - begin);
      result.push_back(prefix);
    }
    begin = end + 1;
  }
  return result;
}

Handle group_create_plist(std::string_view where) {
  Handle plist = make_handle(H5Pcreate(H5P_GROUP_CREATE), Kind::kPropertyList, "H5Pcreate", where);
  check(H5Pset_link_creation_order(plist.get(), kTrackOrder), "H5Pset_link_creation_order", where);
  check(H5Pset_attr_creation_order(plist.get(), kTrackOrder), "H5Pset_attr_creation_order", where);
  return plist;
}

herr_t collect_link_name(hid_t /*group*/, const char* name, const H5L_info_t* /*info*/,
                         void* data) {
  static_cast<std::vector<std::string>*>(data)->emplace_back(name);
  return 0;
}

}  // namespace

void Group::create_missing_parents(std::string_view name) {
  const std::vector<std::string> parts = prefixes(name);
  if (parts.size() < 2) return;
  const Handle plist = group_create_plist(where());
  for (std::size_t i = 0; i + 1 < parts.size(); ++i) {
    if (exists(parts[i])) continue;
    make_handle(H5Gcreate2(id(), parts[i].c_str(), H5P_DEFAULT, plist.get(), H5P_DEFAULT),
                Kind::kGroup, "H5Gcreate2", file_name_ + ":" + child_path(parts[i]))
        .close(where());
  }
}

Group Group::create_group(std::string_view name) {
  const std::vector<std::string> parts = prefixes(name);
  if (parts.empty()) throw Error("Group::create_group", where(), "empty group name");
  create_missing_parents(name);
  const std::string path = child_path(parts.back());
  const Handle plist = group_create_plist(where());
  return Group(
      make_handle(H5Gcreate2(id(), parts.back().c_str(), H5P_DEFAULT, plist.get(), H5P_DEFAULT),
                  Kind::kGroup, "H5Gcreate2", file_name_ + ":" + path),
      file_name_, path);
}

Group Group::open_group(std::string_view name) const {
  const std::string path = child_path(name);
  const H5I_type_t type = object_type(name);
  if (type == H5I_BADID) throw Error("open group", file_name_ + ":" + path, "no such group");
  if (type != H5I_GROUP)
    throw Error("open group", file_name_ + ":" + path, "object is not a group");
  return Group(make_handle(H5Gopen2(id(), std::string(name).c_str(), H5P_DEFAULT), Kind::kGroup,
                           "H5Gopen2", file_name_ + ":" + path),
               file_name_, path);
}

bool Group::exists(std::string_view name) const {
  for (const std::string& prefix : prefixes(name)) {
    if (!check_tri(H5Lexists(id(), prefix.c_str(), H5P_DEFAULT), "H5Lexists", where())) {
      return false;
    }
  }
  return true;
}

H5I_type_t Group::object_type(std::string_view name) const {
  if (!exists(name)) return H5I_BADID;
  const Handle object = make_handle(H5Oopen(id(), std::string(name).c_str(), H5P_DEFAULT),
                                    Kind::kObject, "H5Oopen", file_name_ + ":" + child_path(name));
  return H5Iget_type(object.get());
}

bool Group::is_group(std::string_view name) const { return object_type(name) == H5I_GROUP; }

bool Group::is_dataset(std::string_view name) const { return object_type(name) == H5I_DATASET; }

std::vector<std::string> Group::child_names() const {
  const Handle plist =
      make_handle(H5Gget_create_plist(id()), Kind::kPropertyList, "H5Gget_create_plist", where());
  unsigned flags = 0;
  check(H5Pget_link_creation_order(plist.get(), &flags), "H5Pget_link_creation_order", where());
  const bool by_creation =
      (flags & H5P_CRT_ORDER_TRACKED) != 0 && (flags & H5P_CRT_ORDER_INDEXED) != 0;
  std::vector<std::string> names;
  hsize_t index = 0;
  check(H5Literate(id(), by_creation ? H5_INDEX_CRT_ORDER : H5_INDEX_NAME, H5_ITER_INC, &index,
                   collect_link_name, &names),
        "H5Literate", where());
  return names;
}

Dataset Group::create_extendible_dataset(std::string_view name, Type type,
                                         const std::vector<std::size_t>& row_shape,
                                         std::size_t chunk_rows, int deflate_level) {
  const std::string path = child_path(name);
  const std::string at = file_name_ + ":" + path;
  if (chunk_rows == 0) throw Error("create dataset", at, "chunk_rows must be positive");
  if (deflate_level < 0 || deflate_level > 9) {
    throw Error("create dataset", at, "deflate level must be in [0, 9]");
  }
  std::vector<hsize_t> dims = {0};
  std::vector<hsize_t> max_dims = {H5S_UNLIMITED};
  std::vector<hsize_t> chunk = {chunk_rows};
  for (const std::size_t n : row_shape) {
    if (n == 0) throw Error("create dataset", at, "row dimensions must be positive");
    dims.push_back(n);
    max_dims.push_back(n);
    chunk.push_back(n);
  }
  const Handle space =
      make_handle(H5Screate_simple(static_cast<int>(dims.size()), dims.data(), max_dims.data()),
                  Kind::kDataspace, "H5Screate_simple", at);
  const Handle plist =
      make_handle(H5Pcreate(H5P_DATASET_CREATE), Kind::kPropertyList, "H5Pcreate", at);
  check(H5Pset_chunk(plist.get(), static_cast<int>(chunk.size()), chunk.data()), "H5Pset_chunk",
        at);
  if (deflate_level > 0) {
    check(H5Pset_shuffle(plist.get()), "H5Pset_shuffle", at);
    check(H5Pset_deflate(plist.get(), static_cast<unsigned>(deflate_level)), "H5Pset_deflate", at);
  }
  check(H5Pset_attr_creation_order(plist.get(), kTrackOrder), "H5Pset_attr_creation_order", at);
  create_missing_parents(name);
  return Dataset(make_handle(H5Dcreate2(id(), std::string(name).c_str(), file_type(type),
                                        space.get(), H5P_DEFAULT, plist.get(), H5P_DEFAULT),
                             Kind::kDataset, "H5Dcreate2", at),
                 file_name_, path);
}

Dataset Group::create_fixed_dataset(std::string_view name, Type type,
                                    const std::vector<std::size_t>& shape) {
  const std::string path = child_path(name);
  const std::string at = file_name_ + ":" + path;
  std::vector<hsize_t> dims(shape.begin(), shape.end());
  const Handle space =
      dims.empty()
          ? make_handle(H5Screate(H5S_SCALAR), Kind::kDataspace, "H5Screate", at)
          : make_handle(H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr),
                        Kind::kDataspace, "H5Screate_simple", at);
  const Handle plist =
      make_handle(H5Pcreate(H5P_DATASET_CREATE), Kind::kPropertyList, "H5Pcreate", at);
  check(H5Pset_layout(plist.get(), H5D_CONTIGUOUS), "H5Pset_layout", at);
  check(H5Pset_alloc_time(plist.get(), H5D_ALLOC_TIME_EARLY), "H5Pset_alloc_time", at);
  check(H5Pset_fill_time(plist.get(), H5D_FILL_TIME_ALLOC), "H5Pset_fill_time", at);
  check(H5Pset_attr_creation_order(plist.get(), kTrackOrder), "H5Pset_attr_creation_order", at);
  create_missing_parents(name);
  return Dataset(make_handle(H5Dcreate2(id(), std::string(name).c_str(), file_type(type),
                                        space.get(), H5P_DEFAULT, plist.get(), H5P_DEFAULT),
                             Kind::kDataset, "H5Dcreate2", at),
                 file_name_, path);
}

Dataset Group::open_dataset(std::string_view name) const {
  const std::string path = child_path(name);
  const std::string at = file_name_ + ":" + path;
  const H5I_type_t type = object_type(name);
  if (type == H5I_BADID) throw Error("open dataset", at, "no such dataset");
  if (type != H5I_DATASET) throw Error("open dataset", at, "object is not a dataset");
  return Dataset(make_handle(H5Dopen2(id(), std::string(name).c_str(), H5P_DEFAULT), Kind::kDataset,
                             "H5Dopen2", at),
                 file_name_, path);
}

}  // namespace h5
