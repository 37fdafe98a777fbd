#include "h5/handle.h"

#include <mutex>
#include <utility>

namespace h5 {
namespace {

herr_t close_id(hid_t id, Kind kind) {
  switch (kind) {
    case Kind::kFile:
      return H5Fclose(id);
    case Kind::kGroup:
      return H5Gclose(id);
    case Kind::kDataset:
      return H5Dclose(id);
    case Kind::kDataspace:
      return H5Sclose(id);
    case Kind::kDatatype:
      return H5Tclose(id);
    case Kind::kAttribute:
      return H5Aclose(id);
    case Kind::kPropertyList:
      return H5Pclose(id);
    case Kind::kObject:
      return H5Oclose(id);
  }
  return -1;
}

struct Innermost {
  bool found = false;
  std::string text;
};

// H5Ewalk2 with H5E_WALK_UPWARD visits the innermost record first.
herr_t keep_innermost(unsigned /*n*/, const H5E_error2_t* record, void* data) {
  auto* innermost = static_cast<Innermost*>(data);
  if (innermost->found) return 0;
  innermost->found = true;
  innermost->text = record->desc != nullptr ? record->desc : "";
  char minor[256] = {};
  if (H5Eget_msg(record->min_num, nullptr, minor, sizeof minor) > 0 && minor[0] != '\0') {
    if (!innermost->text.empty()) innermost->text += ": ";
    innermost->text += minor;
  }
  return 0;
}

}  // namespace

Error::Error(std::string_view call, std::string_view where, std::string_view detail)
    : std::runtime_error(std::string(where) + ": " + std::string(call) + ": " +
                         std::string(detail)),
      call_(call),
      where_(where) {}

Handle::~Handle() {
  if (valid()) close_id(id_, kind_);  // errors cannot be reported from a destructor
}

Handle::Handle(Handle&& other) noexcept
    : id_(std::exchange(other.id_, H5I_INVALID_HID)), kind_(other.kind_) {}

Handle& Handle::operator=(Handle&& other) noexcept {
  if (this != &other) {
    if (valid()) close_id(id_, kind_);
    id_ = std::exchange(other.id_, H5I_INVALID_HID);
    kind_ = other.kind_;
  }
  return *this;
}

void Handle::close(std::string_view where) {
  if (!valid()) return;
  const hid_t id = std::exchange(id_, H5I_INVALID_HID);
  check(close_id(id, kind_), "close", where);
}

void silence_error_printing() {
  static std::once_flag once;
  std::call_once(once, [] { H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr); });
}

std::string take_error_message() {
  Innermost innermost;
  H5Ewalk2(H5E_DEFAULT, H5E_WALK_UPWARD, keep_innermost, &innermost);
  H5Eclear2(H5E_DEFAULT);
  if (!innermost.found || innermost.text.empty()) return "no HDF5 error message";
  return innermost.text;
}

hid_t check_id(hid_t id, std::string_view call, std::string_view where) {
  if (id < 0) throw Error(call, where, take_error_message());
  return id;
}

void check(herr_t status, std::string_view call, std::string_view where) {
  if (status < 0) throw Error(call, where, take_error_message());
}

bool check_tri(htri_t status, std::string_view call, std::string_view where) {
  if (status < 0) throw Error(call, where, take_error_message());
  return status > 0;
}

Handle make_handle(hid_t id, Kind kind, std::string_view call, std::string_view where) {
  return Handle(check_id(id, call, where), kind);
}

}  // namespace h5
