// JsonWriter: a minimal streaming JSON writer (objects, arrays, strings, numbers, booleans,
// null) with two-space indentation. Non-finite numbers are written as null, since JSON has no
// NaN; numbers are the shortest text that reads back to the same double.
//
// Not here: parsing.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace fits {

class JsonWriter {
 public:
  JsonWriter& begin_object();
  JsonWriter& end_object();
  JsonWriter& begin_array();
  JsonWriter& end_array();
  // The key of the next value inside an object.
  JsonWriter& key(std::string_view name);
  JsonWriter& value(std::string_view text);
  JsonWriter& value(const char* text) { return value(std::string_view(text)); }
  JsonWriter& value(double number);
  JsonWriter& value(std::int64_t number);
  JsonWriter& value(int number) { return value(static_cast<std::int64_t>(number)); }
  JsonWriter& value(bool flag);
  JsonWriter& null();

  const std::string& str() const { return text_; }

 private:
  void before_value();
  void newline();
  void write_string(std::string_view s);

  std::string text_;
  // Per open container: whether it has an element yet.
  std::vector<bool> has_element_;
  bool after_key_ = false;
};

// The shortest round-trip decimal text of x ("nan", "inf" for non-finite values).
std::string shortest(double x);

}  // namespace fits
