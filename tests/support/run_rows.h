// Reading the rows a run sends to its sink: where an observable's values start in a row, and
// whether two rows (or position arrays) are the same bits.
#pragma once

#include <gtest/gtest.h>

#include <cstring>
#include <string_view>
#include <vector>

#include "sim/io/scene.h"
#include "sim/protocol/shear_run.h"

namespace sim {

// Offset of an observable's first value in a row (a test failure if it is not recorded).
inline std::size_t column(const io::SceneSpec& spec, std::string_view name) {
  std::size_t offset = 0;
  for (const auto& c : series_layout(spec)) {
    if (c.name == name) return offset;
    offset += c.width();
  }
  ADD_FAILURE() << "not recorded: " << name;
  return 0;
}

inline bool same_bits(const std::vector<double>& a, const std::vector<double>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(double)) == 0;
}

}  // namespace sim
