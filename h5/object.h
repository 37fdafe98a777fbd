// Object: an open group or dataset, and its attributes.
//
// The base of Group and Dataset. It holds the handle, the file name and the object's path, so
// that every error can say "run.h5:/parameters: attribute 'seed' is missing". Attributes are
// scalars (bool, int64, uint64, double, string) or 1-D vectors (int64, double, string):
//   - bool is stored as h5py stores it, an int8 enum {FALSE = 0, TRUE = 1};
//   - strings are variable-length UTF-8 (fixed-length strings are accepted on read);
//   - writing an existing attribute overwrites it (in place when type and shape match).
// Reads check the stored type class and shape and throw h5::Error naming the attribute when it
// is missing or of another kind; integer reads accept any integer width, double reads any float.
//
// Not here: compound, array, reference or multi-dimensional attributes.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "h5/handle.h"

namespace h5 {

// What an attribute holds, as far as this layer can read it.
enum class AttributeKind {
  kBool,
  kInt64,   // a signed integer scalar (any width)
  kUInt64,  // an unsigned integer scalar (any width)
  kDouble,  // any floating-point scalar
  kString,
  kInt64Vector,
  kDoubleVector,
  kStringVector,
  kOther,  // anything else: readable only with the C API
};

class Object {
 public:
  // False for a default-constructed (empty) or closed object.
  bool valid() const { return handle_.valid(); }
  hid_t id() const { return handle_.get(); }
  const std::string& file_name() const { return file_name_; }
  // Absolute path inside the file, e.g. "/observables/pressure".
  const std::string& path() const { return path_; }
  // "<file name>:<path>", the object as error messages name it.
  std::string where() const { return file_name_ + ":" + path_; }

  bool has_attribute(std::string_view name) const;
  // In creation order when the object tracks it (every object this layer creates does), else
  // in name order.
  std::vector<std::string> attribute_names() const;
  // Throws if the attribute is missing.
  AttributeKind attribute_kind(std::string_view name) const;

  void set_bool_attribute(std::string_view name, bool value);
  void set_int64_attribute(std::string_view name, std::int64_t value);
  void set_uint64_attribute(std::string_view name, std::uint64_t value);
  void set_double_attribute(std::string_view name, double value);
  void set_string_attribute(std::string_view name, std::string_view value);
  void set_int64_vector_attribute(std::string_view name, std::span<const std::int64_t> values);
  void set_double_vector_attribute(std::string_view name, std::span<const double> values);
  void set_string_vector_attribute(std::string_view name, std::span<const std::string> values);

  bool read_bool_attribute(std::string_view name) const;
  std::int64_t read_int64_attribute(std::string_view name) const;
  // Throws if the stored integer is negative.
  std::uint64_t read_uint64_attribute(std::string_view name) const;
  double read_double_attribute(std::string_view name) const;
  std::string read_string_attribute(std::string_view name) const;
  std::vector<std::int64_t> read_int64_vector_attribute(std::string_view name) const;
  std::vector<double> read_double_vector_attribute(std::string_view name) const;
  std::vector<std::string> read_string_vector_attribute(std::string_view name) const;

  // Closes now, reporting errors (the destructor closes too, silently).
  void close() { handle_.close(where()); }

 protected:
  Object() = default;
  Object(Handle handle, std::string file_name, std::string path)
      : handle_(std::move(handle)), file_name_(std::move(file_name)), path_(std::move(path)) {}

  // The path of `name` relative to this object (absolute names are kept).
  std::string child_path(std::string_view name) const;

  Handle handle_;
  std::string file_name_;
  std::string path_;

 private:
  Handle open_attribute(std::string_view name) const;
  // Opens `name` for overwriting if it exists with the same type class, size and shape;
  // otherwise deletes it and creates it anew.
  Handle prepare_attribute(std::string_view name, hid_t file_type, hid_t space) const;
  void write_attribute(std::string_view name, hid_t file_type, hid_t memory_type, hid_t space,
                       const void* data) const;
  // Opens `name` after checking its type class and that it is a scalar (vector false) or a
  // 1-D array (vector true); `*count` receives the number of elements.
  Handle open_checked(std::string_view name, H5T_class_t expected, bool vector,
                      std::size_t* count) const;
};

}  // namespace h5
