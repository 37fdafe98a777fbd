// A minimal JSON writer for command output (objects, arrays, numbers, strings): enough for
// `inspect` and summaries, with numbers in shortest round-trip form.
#pragma once

#include <string>
#include <string_view>
#include <vector>

namespace app {

class Json {
 public:
  Json& begin_object();
  Json& end_object();
  Json& begin_array(std::string_view key = {});
  Json& end_array();
  Json& key(std::string_view k);
  Json& value(double v);
  Json& value(long long v);
  Json& value(int v) { return value(static_cast<long long>(v)); }
  Json& value(bool v);
  Json& value(std::string_view v);
  template <typename T>
  Json& field(std::string_view k, const T& v) {
    key(k);
    return value(v);
  }
  Json& field(std::string_view k, const char* v) { return field(k, std::string_view(v)); }
  const std::string& str() const { return out_; }

 private:
  void separate();
  void write_string(std::string_view v);
  void indent();
  std::string out_;
  std::vector<bool> first_;
  bool after_key_ = false;
};

}  // namespace app
