// JsonWriter: a small streaming writer of JSON text (tables.json, fit.json and other sidecars).
//
// Objects and arrays nest with begin_/end_ calls; keys are written with key(). Numbers use the
// shortest text that reads back to the same double; NaN and infinities, which JSON lacks, are
// written as null. Output is indented two spaces per level.
//
// Not here: parsing, or checking that the calls nest correctly beyond debug assertions.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace common {

class JsonWriter {
 public:
  JsonWriter& begin_object();
  JsonWriter& end_object();
  JsonWriter& begin_array();
  JsonWriter& end_array();
  JsonWriter& key(std::string_view name);

  JsonWriter& value(std::string_view text);
  JsonWriter& value(const char* text) { return value(std::string_view(text)); }
  JsonWriter& value(const std::string& text) { return value(std::string_view(text)); }
  JsonWriter& value(double x);
  JsonWriter& value(std::int64_t x);
  JsonWriter& value(int x) { return value(static_cast<std::int64_t>(x)); }
  JsonWriter& value(std::uint64_t x);
  JsonWriter& value(bool x);
  JsonWriter& null();
  // Inserts already-formatted JSON (e.g. a nested document) as one value.
  JsonWriter& raw(std::string_view json);

  const std::string& str() const { return out_; }

 private:
  void before_value();
  void newline();
  void append_string(std::string_view text);

  std::string out_;
  struct Level {
    bool array;
    bool empty;
  };
  std::vector<Level> stack_;
  bool after_key_ = false;
};

}  // namespace common
