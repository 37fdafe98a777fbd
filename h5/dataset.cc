#include "h5/dataset.h"

#include <functional>
#include <numeric>
#include <string>

namespace h5 {
namespace {

std::string shape_text(const std::vector<std::size_t>& shape) {
  std::string text = "[";
  for (std::size_t i = 0; i < shape.size(); ++i) {
    if (i > 0) text += ",";
    text += std::to_string(shape[i]);
  }
  return text + "]";
}

}  // namespace

std::vector<std::size_t> Dataset::shape() const {
  const Handle space = make_handle(H5Dget_space(id()), Kind::kDataspace, "H5Dget_space", where());
  const int rank = H5Sget_simple_extent_ndims(space.get());
  check(rank, "H5Sget_simple_extent_ndims", where());
  std::vector<hsize_t> dims(static_cast<std::size_t>(rank));
  check(H5Sget_simple_extent_dims(space.get(), dims.data(), nullptr), "H5Sget_simple_extent_dims",
        where());
  return std::vector<std::size_t>(dims.begin(), dims.end());
}

std::size_t Dataset::rows() const {
  const std::vector<std::size_t> dims = shape();
  return dims.empty() ? 1 : dims.front();
}

std::size_t Dataset::row_size() const {
  const std::vector<std::size_t> dims = shape();
  if (dims.empty()) return 1;
  return std::accumulate(dims.begin() + 1, dims.end(), std::size_t{1}, std::multiplies<>());
}

Type Dataset::type() const {
  const Handle type = make_handle(H5Dget_type(id()), Kind::kDatatype, "H5Dget_type", where());
  const H5T_class_t type_class = H5Tget_class(type.get());
  const std::size_t size = H5Tget_size(type.get());
  if (type_class == H5T_FLOAT && size == 8) return Type::kFloat64;
  if (type_class == H5T_INTEGER && H5Tget_sign(type.get()) == H5T_SGN_2) {
    if (size == 8) return Type::kInt64;
    if (size == 4) return Type::kInt32;
  }
  throw Error("Dataset::type", where(), "stored type is not float64, int64 or int32");
}

bool Dataset::extendible() const {
  const Handle space = make_handle(H5Dget_space(id()), Kind::kDataspace, "H5Dget_space", where());
  const int rank = H5Sget_simple_extent_ndims(space.get());
  check(rank, "H5Sget_simple_extent_ndims", where());
  if (rank == 0) return false;
  std::vector<hsize_t> dims(static_cast<std::size_t>(rank));
  std::vector<hsize_t> max_dims(static_cast<std::size_t>(rank));
  check(H5Sget_simple_extent_dims(space.get(), dims.data(), max_dims.data()),
        "H5Sget_simple_extent_dims", where());
  return max_dims.front() == H5S_UNLIMITED;
}

void Dataset::refresh() { check(H5Drefresh(id()), "H5Drefresh", where()); }

void Dataset::append_raw(hid_t memory_type, const void* data, std::size_t n) {
  std::vector<std::size_t> dims = shape();
  const std::size_t per_row = row_size();
  if (dims.empty() || !extendible()) {
    throw Error("Dataset::append", where(), "dataset is not extendible along dimension 0");
  }
  if (n % per_row != 0) {
    throw Error("Dataset::append", where(),
                std::to_string(n) + " values are not whole rows of " + std::to_string(per_row) +
                    " (shape " + shape_text(dims) + ")");
  }
  const std::size_t added = n / per_row;
  if (added == 0) return;
  std::vector<hsize_t> extent(dims.begin(), dims.end());
  std::vector<hsize_t> start(dims.size(), 0);
  std::vector<hsize_t> count(dims.begin(), dims.end());
  start.front() = extent.front();
  count.front() = added;
  extent.front() += added;
  check(H5Dset_extent(id(), extent.data()), "H5Dset_extent", where());
  const Handle file_space =
      make_handle(H5Dget_space(id()), Kind::kDataspace, "H5Dget_space", where());
  check(H5Sselect_hyperslab(file_space.get(), H5S_SELECT_SET, start.data(), nullptr, count.data(),
                            nullptr),
        "H5Sselect_hyperslab", where());
  const Handle memory_space =
      make_handle(H5Screate_simple(static_cast<int>(count.size()), count.data(), nullptr),
                  Kind::kDataspace, "H5Screate_simple", where());
  check(H5Dwrite(id(), memory_type, memory_space.get(), file_space.get(), H5P_DEFAULT, data),
        "H5Dwrite", where());
}

void Dataset::write_raw(hid_t memory_type, const void* data, std::size_t n) {
  const std::vector<std::size_t> dims = shape();
  const std::size_t elements =
      std::accumulate(dims.begin(), dims.end(), std::size_t{1}, std::multiplies<>());
  if (n != elements) {
    throw Error("Dataset::write", where(),
                std::to_string(n) + " values for a dataset of shape " + shape_text(dims));
  }
  if (n == 0) return;
  check(H5Dwrite(id(), memory_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data), "H5Dwrite", where());
}

void Dataset::read_raw(hid_t memory_type, void* out, std::size_t start, std::size_t count) const {
  const std::vector<std::size_t> dims = shape();
  if (dims.empty()) {  // scalar dataset: one row of one value
    if (start != 0 || count != 1) {
      throw Error("Dataset::read", where(), "a scalar dataset has exactly one row");
    }
    check(H5Dread(id(), memory_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, out), "H5Dread", where());
    return;
  }
  if (start > dims.front() || count > dims.front() - start) {
    throw Error("Dataset::read", where(),
                "rows [" + std::to_string(start) + ", " + std::to_string(start + count) +
                    ") out of range for shape " + shape_text(dims));
  }
  if (count == 0) return;
  std::vector<hsize_t> offset(dims.size(), 0);
  std::vector<hsize_t> size(dims.begin(), dims.end());
  offset.front() = start;
  size.front() = count;
  const Handle file_space =
      make_handle(H5Dget_space(id()), Kind::kDataspace, "H5Dget_space", where());
  check(H5Sselect_hyperslab(file_space.get(), H5S_SELECT_SET, offset.data(), nullptr, size.data(),
                            nullptr),
        "H5Sselect_hyperslab", where());
  const Handle memory_space =
      make_handle(H5Screate_simple(static_cast<int>(size.size()), size.data(), nullptr),
                  Kind::kDataspace, "H5Screate_simple", where());
  check(H5Dread(id(), memory_type, memory_space.get(), file_space.get(), H5P_DEFAULT, out),
        "H5Dread", where());
}

void Dataset::require_integer(const char* call) const {
  const Handle type = make_handle(H5Dget_type(id()), Kind::kDatatype, "H5Dget_type", where());
  if (H5Tget_class(type.get()) != H5T_INTEGER) {
    throw Error(call, where(), "dataset does not hold integers");
  }
}

void Dataset::append(std::span<const double> values) {
  append_raw(H5T_NATIVE_DOUBLE, values.data(), values.size());
}
void Dataset::append(std::span<const std::int64_t> values) {
  append_raw(H5T_NATIVE_INT64, values.data(), values.size());
}
void Dataset::append(std::span<const std::int32_t> values) {
  append_raw(H5T_NATIVE_INT32, values.data(), values.size());
}

void Dataset::write(std::span<const double> values) {
  write_raw(H5T_NATIVE_DOUBLE, values.data(), values.size());
}
void Dataset::write(std::span<const std::int64_t> values) {
  write_raw(H5T_NATIVE_INT64, values.data(), values.size());
}
void Dataset::write(std::span<const std::int32_t> values) {
  write_raw(H5T_NATIVE_INT32, values.data(), values.size());
}

std::vector<double> Dataset::read_float64() const { return read_float64(0, rows()); }

std::vector<double> Dataset::read_float64(std::size_t start, std::size_t count) const {
  std::vector<double> values(count * row_size());
  read_raw(H5T_NATIVE_DOUBLE, values.data(), start, count);
  return values;
}

std::vector<std::int64_t> Dataset::read_int64() const { return read_int64(0, rows()); }

std::vector<std::int64_t> Dataset::read_int64(std::size_t start, std::size_t count) const {
  require_integer("Dataset::read_int64");
  std::vector<std::int64_t> values(count * row_size());
  read_raw(H5T_NATIVE_INT64, values.data(), start, count);
  return values;
}

std::vector<std::int32_t> Dataset::read_int32() const { return read_int32(0, rows()); }

std::vector<std::int32_t> Dataset::read_int32(std::size_t start, std::size_t count) const {
  require_integer("Dataset::read_int32");
  std::vector<std::int32_t> values(count * row_size());
  read_raw(H5T_NATIVE_INT32, values.data(), start, count);
  return values;
}

std::optional<ChunkLayout> Dataset::chunk_layout() const {
  const Handle plist =
      make_handle(H5Dget_create_plist(id()), Kind::kPropertyList, "H5Dget_create_plist", where());
  const H5D_layout_t layout = H5Pget_layout(plist.get());
  check(layout, "H5Pget_layout", where());
  if (layout != H5D_CHUNKED) return std::nullopt;
  ChunkLayout result;
  const int rank = H5Pget_chunk(plist.get(), 0, nullptr);
  check(rank, "H5Pget_chunk", where());
  std::vector<hsize_t> dims(static_cast<std::size_t>(rank));
  check(H5Pget_chunk(plist.get(), rank, dims.data()), "H5Pget_chunk", where());
  result.chunk_shape.assign(dims.begin(), dims.end());
  const int n_filters = H5Pget_nfilters(plist.get());
  check(n_filters, "H5Pget_nfilters", where());
  for (int i = 0; i < n_filters; ++i) {
    unsigned flags = 0;
    std::size_t n_values = 0;
    unsigned config = 0;
    const H5Z_filter_t filter = H5Pget_filter2(plist.get(), static_cast<unsigned>(i), &flags,
                                               &n_values, nullptr, 0, nullptr, &config);
    check(filter, "H5Pget_filter2", where());
    result.filters.push_back(static_cast<int>(filter));
  }
  const Handle type = make_handle(H5Dget_type(id()), Kind::kDatatype, "H5Dget_type", where());
  result.element_size = H5Tget_size(type.get());
  result.little_endian = H5Tget_order(type.get()) == H5T_ORDER_LE;
  return result;
}

std::vector<unsigned char> Dataset::read_chunk(std::size_t first_row,
                                               std::uint32_t* filter_mask) const {
  const std::vector<std::size_t> dims = shape();
  if (dims.empty() || first_row >= dims.front()) {
    throw Error("Dataset::read_chunk", where(),
                "row " + std::to_string(first_row) + " out of range for shape " + shape_text(dims));
  }
  std::vector<hsize_t> offset(dims.size(), 0);
  offset.front() = first_row;
  hsize_t size = 0;
  check(H5Dget_chunk_storage_size(id(), offset.data(), &size), "H5Dget_chunk_storage_size",
        where());
  std::vector<unsigned char> bytes(size);
  std::uint32_t mask = 0;
  if (size > 0) {
    check(H5Dread_chunk(id(), H5P_DEFAULT, offset.data(), &mask, bytes.data()), "H5Dread_chunk",
          where());
  }
  if (filter_mask != nullptr) *filter_mask = mask;
  return bytes;
}

}  // namespace h5
