// Number formats: round_trip() for data and settings, short_number() (at most six significant
// digits: "0.05", "1e-05") for file names and progress lines.
#pragma once

#include <charconv>
#include <cstdio>
#include <string>

namespace common {

// The shortest decimal text that reads back to exactly v ("nan", "inf", "-inf" for the
// non-finite values): how data and settings are written.
inline std::string round_trip(double v) {
  char buf[32];  // holds any double in shortest form
  const auto result = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, result.ptr);
}

inline std::string short_number(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

}  // namespace common
