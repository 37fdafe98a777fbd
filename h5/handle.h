// Owning handles and error checking for the HDF5 C API.
//
// Every hid_t the h5 layer obtains goes straight into a Handle, which closes it exactly once with
// the close function of its kind, also while an exception unwinds. Every C call is checked: a
// failure throws h5::Error naming the call, the object ("file.h5:/group/dataset") and the
// innermost message of the HDF5 error stack. The library's own printing of that stack to stderr
// is switched off.
//
// Not here: reference counting (handles are move-only), thread safety (the Debian HDF5 build is
// not thread-safe: use HDF5 from one thread at a time), and any knowledge of what objects mean.
#pragma once

#include <hdf5.h>

#include <stdexcept>
#include <string>
#include <string_view>

namespace h5 {

// An HDF5 call failed, or an h5-layer precondition on file contents did not hold.
// what() reads "<where>: <call>: <detail>".
class Error : public std::runtime_error {
 public:
  Error(std::string_view call, std::string_view where, std::string_view detail);

  const std::string& call() const { return call_; }
  const std::string& where() const { return where_; }

 private:
  std::string call_;
  std::string where_;
};

// What an hid_t refers to; selects the close function.
enum class Kind {
  kFile,
  kGroup,
  kDataset,
  kDataspace,
  kDatatype,
  kAttribute,
  kPropertyList,
  kObject,  // any group, dataset or committed datatype opened with H5Oopen
};

// Move-only owner of one hid_t. An empty handle holds H5I_INVALID_HID. Never wrap predefined
// library ids (H5T_NATIVE_DOUBLE, H5P_DEFAULT, ...): they must not be closed.
class Handle {
 public:
  Handle() = default;
  Handle(hid_t id, Kind kind) noexcept : id_(id), kind_(kind) {}
  ~Handle();

  Handle(Handle&& other) noexcept;
  Handle& operator=(Handle&& other) noexcept;
  Handle(const Handle&) = delete;
  Handle& operator=(const Handle&) = delete;

  hid_t get() const { return id_; }
  bool valid() const { return id_ >= 0; }
  Kind kind() const { return kind_; }

  // Closes now and throws h5::Error if the library reports a failure (the destructor closes
  // too but has to swallow errors). A no-op on an empty handle.
  void close(std::string_view where);

 private:
  hid_t id_ = H5I_INVALID_HID;
  Kind kind_ = Kind::kPropertyList;
};

// Switches off HDF5's printing of its error stack to stderr, once per process. Every function
// of this layer that opens or creates a file calls it; call it before raw C calls of your own.
void silence_error_printing();

// The innermost (most specific) description on the current thread's HDF5 error stack, with
// the minor error message, e.g. "unable to open file: file signature not found"; clears the
// stack. Returns "no HDF5 error message" if the stack is empty.
std::string take_error_message();

// Checks the result of a C call: returns `id`, or throws Error(call, where, innermost message).
hid_t check_id(hid_t id, std::string_view call, std::string_view where);
// Throws Error if `status` is negative.
void check(herr_t status, std::string_view call, std::string_view where);
// For htri_t results: throws if negative, otherwise returns status > 0.
bool check_tri(htri_t status, std::string_view call, std::string_view where);

// check_id, then wrap the id in a Handle of `kind`.
Handle make_handle(hid_t id, Kind kind, std::string_view call, std::string_view where);

}  // namespace h5
