#include "h5/object.h"

#include <limits>

namespace h5 {
namespace {

// h5py's representation of bool, so Python readers get numpy bools.
Handle bool_type(std::string_view where) {
  Handle type =
      make_handle(H5Tenum_create(H5T_NATIVE_INT8), Kind::kDatatype, "H5Tenum_create", where);
  std::int8_t value = 0;
  check(H5Tenum_insert(type.get(), "FALSE", &value), "H5Tenum_insert", where);
  value = 1;
  check(H5Tenum_insert(type.get(), "TRUE", &value), "H5Tenum_insert", where);
  return type;
}

Handle variable_string_type(std::string_view where) {
  Handle type = make_handle(H5Tcopy(H5T_C_S1), Kind::kDatatype, "H5Tcopy", where);
  check(H5Tset_size(type.get(), H5T_VARIABLE), "H5Tset_size", where);
  check(H5Tset_cset(type.get(), H5T_CSET_UTF8), "H5Tset_cset", where);
  return type;
}

Handle scalar_space(std::string_view where) {
  return make_handle(H5Screate(H5S_SCALAR), Kind::kDataspace, "H5Screate", where);
}

Handle vector_space(std::size_t n, std::string_view where) {
  const hsize_t dims[1] = {n};
  return make_handle(H5Screate_simple(1, dims, nullptr), Kind::kDataspace, "H5Screate_simple",
                     where);
}

// An enum with exactly the members FALSE = 0 and TRUE = 1 (any integer base).
bool is_bool_enum(hid_t type) {
  if (H5Tget_class(type) != H5T_ENUM || H5Tget_nmembers(type) != 2) return false;
  for (const char* name : {"FALSE", "TRUE"}) {
    long long value = -1;
    if (H5Tenum_valueof(type, name, &value) < 0) {
      H5Eclear2(H5E_DEFAULT);
      return false;
    }
  }
  return true;
}

// Shape of an attribute's dataspace.
struct Extent {
  bool scalar = false;
  int rank = 0;
  std::size_t elements = 0;
};

Extent extent_of(hid_t space, std::string_view where) {
  Extent extent;
  const H5S_class_t space_class = H5Sget_simple_extent_type(space);
  extent.scalar = space_class == H5S_SCALAR;
  extent.rank = H5Sget_simple_extent_ndims(space);
  check(extent.rank, "H5Sget_simple_extent_ndims", where);
  const hssize_t n = H5Sget_simple_extent_npoints(space);
  check_id(n, "H5Sget_simple_extent_npoints", where);
  extent.elements = static_cast<std::size_t>(n);
  return extent;
}

const char* class_name(H5T_class_t type_class) {
  switch (type_class) {
    case H5T_INTEGER:
      return "integer";
    case H5T_FLOAT:
      return "floating-point";
    case H5T_STRING:
      return "string";
    case H5T_ENUM:
      return "enum";
    default:
      return "other";
  }
}

herr_t collect_attribute_name(hid_t /*location*/, const char* name, const H5A_info_t* /*info*/,
                              void* data) {
  static_cast<std::vector<std::string>*>(data)->emplace_back(name);
  return 0;
}

}  // namespace

std::string Object::child_path(std::string_view name) const {
  if (!name.empty() && name.front() == '/') return std::string(name);
  if (path_ == "/") return "/" + std::string(name);
  return path_ + "/" + std::string(name);
}

bool Object::has_attribute(std::string_view name) const {
  return check_tri(H5Aexists(id(), std::string(name).c_str()), "H5Aexists", where());
}

std::vector<std::string> Object::attribute_names() const {
  // Creation-order iteration needs the order tracked and indexed on this object.
  Handle plist;
  const H5I_type_t type = H5Iget_type(id());
  if (type == H5I_GROUP) {
    plist =
        make_handle(H5Gget_create_plist(id()), Kind::kPropertyList, "H5Gget_create_plist", where());
  } else if (type == H5I_DATASET) {
    plist =
        make_handle(H5Dget_create_plist(id()), Kind::kPropertyList, "H5Dget_create_plist", where());
  }
  unsigned flags = 0;
  if (plist.valid()) {
    check(H5Pget_attr_creation_order(plist.get(), &flags), "H5Pget_attr_creation_order", where());
  }
  const bool by_creation =
      (flags & H5P_CRT_ORDER_TRACKED) != 0 && (flags & H5P_CRT_ORDER_INDEXED) != 0;
  std::vector<std::string> names;
  hsize_t index = 0;
  check(H5Aiterate2(id(), by_creation ? H5_INDEX_CRT_ORDER : H5_INDEX_NAME, H5_ITER_INC, &index,
                    collect_attribute_name, &names),
        "H5Aiterate2", where());
  return names;
}

Handle Object::open_attribute(std::string_view name) const {
  if (!has_attribute(name)) {
    throw Error("read attribute", where(), "attribute '" + std::string(name) + "' is missing");
  }
  return make_handle(H5Aopen(id(), std::string(name).c_str(), H5P_DEFAULT), Kind::kAttribute,
                     "H5Aopen '" + std::string(name) + "'", where());
}

AttributeKind Object::attribute_kind(std::string_view name) const {
  const Handle attribute = open_attribute(name);
  const Handle type =
      make_handle(H5Aget_type(attribute.get()), Kind::kDatatype, "H5Aget_type", where());
  const Handle space =
      make_handle(H5Aget_space(attribute.get()), Kind::kDataspace, "H5Aget_space", where());
  const Extent extent = extent_of(space.get(), where());
  const bool vector = !extent.scalar && extent.rank == 1;
  if (!extent.scalar && !vector) return AttributeKind::kOther;
  switch (H5Tget_class(type.get())) {
    case H5T_ENUM:
      return is_bool_enum(type.get()) && extent.scalar ? AttributeKind::kBool
                                                       : AttributeKind::kOther;
    case H5T_INTEGER:
      if (vector) return AttributeKind::kInt64Vector;
      return H5Tget_sign(type.get()) == H5T_SGN_NONE ? AttributeKind::kUInt64
                                                     : AttributeKind::kInt64;
    case H5T_FLOAT:
      return vector ? AttributeKind::kDoubleVector : AttributeKind::kDouble;
    case H5T_STRING:
      return vector ? AttributeKind::kStringVector : AttributeKind::kString;
    default:
      return AttributeKind::kOther;
  }
}

Handle Object::prepare_attribute(std::string_view name, hid_t file_type, hid_t space) const {
  const std::string key(name);
  if (has_attribute(name)) {
    Handle existing = make_handle(H5Aopen(id(), key.c_str(), H5P_DEFAULT), Kind::kAttribute,
                                  "H5Aopen '" + key + "'", where());
    const Handle type =
        make_handle(H5Aget_type(existing.get()), Kind::kDatatype, "H5Aget_type", where());
    const Handle existing_space =
        make_handle(H5Aget_space(existing.get()), Kind::kDataspace, "H5Aget_space", where());
    const bool same_type = check_tri(H5Tequal(type.get(), file_type), "H5Tequal", where());
    const bool same_shape =
        check_tri(H5Sextent_equal(existing_space.get(), space), "H5Sextent_equal", where());
    if (same_type && same_shape) return existing;
    existing.close(where());
    check(H5Adelete(id(), key.c_str()), "H5Adelete '" + key + "'", where());
  }
  return make_handle(H5Acreate2(id(), key.c_str(), file_type, space, H5P_DEFAULT, H5P_DEFAULT),
                     Kind::kAttribute, "H5Acreate2 '" + key + "'", where());
}

void Object::write_attribute(std::string_view name, hid_t file_type, hid_t memory_type, hid_t space,
                             const void* data) const {
  Handle attribute = prepare_attribute(name, file_type, space);
  check(H5Awrite(attribute.get(), memory_type, data), "H5Awrite '" + std::string(name) + "'",
        where());
  attribute.close(where());
}

void Object::set_bool_attribute(std::string_view name, bool value) {
  const Handle type = bool_type(where());
  const std::int8_t stored = value ? 1 : 0;
  write_attribute(name, type.get(), type.get(), scalar_space(where()).get(), &stored);
}

void Object::set_int64_attribute(std::string_view name, std::int64_t value) {
  write_attribute(name, H5T_STD_I64LE, H5T_NATIVE_INT64, scalar_space(where()).get(), &value);
}

void Object::set_uint64_attribute(std::string_view name, std::uint64_t value) {
  write_attribute(name, H5T_STD_U64LE, H5T_NATIVE_UINT64, scalar_space(where()).get(), &value);
}

void Object::set_double_attribute(std::string_view name, double value) {
  write_attribute(name, H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, scalar_space(where()).get(), &value);
}

void Object::set_string_attribute(std::string_view name, std::string_view value) {
  const Handle type = variable_string_type(where());
  const std::string text(value);
  const char* data = text.c_str();
  write_attribute(name, type.get(), type.get(), scalar_space(where()).get(), &data);
}

void Object::set_int64_vector_attribute(std::string_view name,
                                        std::span<const std::int64_t> values) {
  write_attribute(name, H5T_STD_I64LE, H5T_NATIVE_INT64, vector_space(values.size(), where()).get(),
                  values.data());
}

void Object::set_double_vector_attribute(std::string_view name, std::span<const double> values) {
  write_attribute(name, H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE,
                  vector_space(values.size(), where()).get(), values.data());
}

void Object::set_string_vector_attribute(std::string_view name,
                                         std::span<const std::string> values) {
  const Handle type = variable_string_type(where());
  std::vector<const char*> data;
  data.reserve(values.size());
  for (const std::string& value : values) data.push_back(value.c_str());
  write_attribute(name, type.get(), type.get(), vector_space(values.size(), where()).get(),
                  data.data());
}

Handle Object::open_checked(std::string_view name, H5T_class_t expected, bool vector,
                            std::size_t* count) const {
  Handle attribute = open_attribute(name);
  const Handle type =
      make_handle(H5Aget_type(attribute.get()), Kind::kDatatype, "H5Aget_type", where());
  const Handle space =
      make_handle(H5Aget_space(attribute.get()), Kind::kDataspace, "H5Aget_space", where());
  const H5T_class_t stored = H5Tget_class(type.get());
  const std::string what = "read attribute '" + std::string(name) + "'";
  if (stored != expected) {
    throw Error(what, where(),
                std::string("expected ") + class_name(expected) + ", stored " + class_name(stored));
  }
  const Extent extent = extent_of(space.get(), where());
  if (vector ? (extent.scalar || extent.rank != 1) : extent.elements != 1) {
    throw Error(what, where(),
                vector ? "expected a 1-D array" : "expected a scalar, stored an array");
  }
  *count = extent.elements;
  return attribute;
}

bool Object::read_bool_attribute(std::string_view name) const {
  std::size_t count = 0;
  const Handle attribute = open_checked(name, H5T_ENUM, false, &count);
  const Handle stored =
      make_handle(H5Aget_type(attribute.get()), Kind::kDatatype, "H5Aget_type", where());
  if (!is_bool_enum(stored.get())) {
    throw Error("read attribute '" + std::string(name) + "'", where(),
                "expected a bool enum {FALSE, TRUE}, stored another enum");
  }
  const Handle type = bool_type(where());
  std::int8_t value = 0;
  check(H5Aread(attribute.get(), type.get(), &value), "H5Aread '" + std::string(name) + "'",
        where());
  return value != 0;
}

std::int64_t Object::read_int64_attribute(std::string_view name) const {
  std::size_t count = 0;
  const Handle attribute = open_checked(name, H5T_INTEGER, false, &count);
  const Handle type =
      make_handle(H5Aget_type(attribute.get()), Kind::kDatatype, "H5Aget_type", where());
  const std::string call = "H5Aread '" + std::string(name) + "'";
  if (H5Tget_sign(type.get()) == H5T_SGN_NONE) {
    std::uint64_t value = 0;
    check(H5Aread(attribute.get(), H5T_NATIVE_UINT64, &value), call, where());
    if (value > static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max())) {
      throw Error(call, where(), "unsigned value does not fit in int64");
    }
    return static_cast<std::int64_t>(value);
  }
  std::int64_t value = 0;
  check(H5Aread(attribute.get(), H5T_NATIVE_INT64, &value), call, where());
  return value;
}

std::uint64_t Object::read_uint64_attribute(std::string_view name) const {
  std::size_t count = 0;
  const Handle attribute = open_checked(name, H5T_INTEGER, false, &count);
  const Handle type =
      make_handle(H5Aget_type(attribute.get()), Kind::kDatatype, "H5Aget_type", where());
  const std::string call = "H5Aread '" + std::string(name) + "'";
  if (H5Tget_sign(type.get()) != H5T_SGN_NONE) {
    std::int64_t value = 0;
    check(H5Aread(attribute.get(), H5T_NATIVE_INT64, &value), call, where());
    if (value < 0) throw Error(call, where(), "negative value for an unsigned attribute");
    return static_cast<std::uint64_t>(value);
  }
  std::uint64_t value = 0;
  check(H5Aread(attribute.get(), H5T_NATIVE_UINT64, &value), call, where());
  return value;
}

double Object::read_double_attribute(std::string_view name) const {
  std::size_t count = 0;
  const Handle attribute = open_checked(name, H5T_FLOAT, false, &count);
  double value = 0.0;
  check(H5Aread(attribute.get(), H5T_NATIVE_DOUBLE, &value), "H5Aread '" + std::string(name) + "'",
        where());
  return value;
}

std::vector<std::int64_t> Object::read_int64_vector_attribute(std::string_view name) const {
  std::size_t count = 0;
  const Handle attribute = open_checked(name, H5T_INTEGER, true, &count);
  std::vector<std::int64_t> values(count);
  if (count > 0) {
    check(H5Aread(attribute.get(), H5T_NATIVE_INT64, values.data()),
          "H5Aread '" + std::string(name) + "'", where());
  }
  return values;
}

std::vector<double> Object::read_double_vector_attribute(std::string_view name) const {
  std::size_t count = 0;
  const Handle attribute = open_checked(name, H5T_FLOAT, true, &count);
  std::vector<double> values(count);
  if (count > 0) {
    check(H5Aread(attribute.get(), H5T_NATIVE_DOUBLE, values.data()),
          "H5Aread '" + std::string(name) + "'", where());
  }
  return values;
}

std::string Object::read_string_attribute(std::string_view name) const {
  std::size_t count = 0;
  const Handle attribute = open_checked(name, H5T_STRING, false, &count);
  const Handle type =
      make_handle(H5Aget_type(attribute.get()), Kind::kDatatype, "H5Aget_type", where());
  const Handle space =
      make_handle(H5Aget_space(attribute.get()), Kind::kDataspace, "H5Aget_space", where());
  const std::string call = "H5Aread '" + std::string(name) + "'";
  if (check_tri(H5Tis_variable_str(type.get()), "H5Tis_variable_str", where())) {
    char* text = nullptr;
    check(H5Aread(attribute.get(), type.get(), &text), call, where());
    std::string value = text != nullptr ? text : "";
    H5Dvlen_reclaim(type.get(), space.get(), H5P_DEFAULT, &text);
    return value;
  }
  const std::size_t size = H5Tget_size(type.get());
  std::string value(size, '\0');
  check(H5Aread(attribute.get(), type.get(), value.data()), call, where());
  value.resize(value.find('\0') == std::string::npos ? size : value.find('\0'));
  if (H5Tget_strpad(type.get()) == H5T_STR_SPACEPAD) {
    value.erase(value.find_last_not_of(' ') + 1);
  }
  return value;
}

std::vector<std::string> Object::read_string_vector_attribute(std::string_view name) const {
  std::size_t count = 0;
  const Handle attribute = open_checked(name, H5T_STRING, true, &count);
  const Handle type =
      make_handle(H5Aget_type(attribute.get()), Kind::kDatatype, "H5Aget_type", where());
  const Handle space =
      make_handle(H5Aget_space(attribute.get()), Kind::kDataspace, "H5Aget_space", where());
  const std::string call = "H5Aread '" + std::string(name) + "'";
  std::vector<std::string> values;
  values.reserve(count);
  if (count == 0) return values;
  if (check_tri(H5Tis_variable_str(type.get()), "H5Tis_variable_str", where())) {
    std::vector<char*> texts(count, nullptr);
    check(H5Aread(attribute.get(), type.get(), texts.data()), call, where());
    for (const char* text : texts) values.emplace_back(text != nullptr ? text : "");
    H5Dvlen_reclaim(type.get(), space.get(), H5P_DEFAULT, texts.data());
    return values;
  }
  const std::size_t size = H5Tget_size(type.get());
  std::string buffer(size * count, '\0');
  check(H5Aread(attribute.get(), type.get(), buffer.data()), call, where());
  const bool space_padded = H5Tget_strpad(type.get()) == H5T_STR_SPACEPAD;
  for (std::size_t i = 0; i < count; ++i) {
    std::string value = buffer.substr(i * size, size);
    value.resize(value.find('\0') == std::string::npos ? size : value.find('\0'));
    if (space_padded) value.erase(value.find_last_not_of(' ') + 1);
    values.push_back(std::move(value));
  }
  return values;
}

}  // namespace h5
