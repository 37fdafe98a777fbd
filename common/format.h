// short_number(): a number in at most six significant digits ("0.05", "1e-05"), for file names
// and progress lines. Not for data: data is written in shortest round-trip form.
#pragma once

#include <cstdio>
#include <string>

namespace common {

inline std::string short_number(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

}  // namespace common
