// Helpers for tests: feed an in-memory series to a RunAnalysis in blocks of a chosen size.
#pragma once

#include <algorithm>
#include <cstddef>
#include <span>
#include <vector>

#include "pipeline/run_analysis.h"
#include "tests/pipeline/naive_reference.h"

namespace pipeline::testing {

template <typename T>
std::span<const T> part(const std::vector<T>& v, std::size_t start, std::size_t count) {
  if (v.empty()) return {};
  return std::span<const T>(v.data() + start, count);
}

// Feeds `s` in blocks of `block_size` states (the last one shorter).
inline void feed(RunAnalysis& analysis, const Series& s, std::size_t block_size) {
  const std::size_t n = s.gamma.size();
  for (std::size_t start = 0; start < n; start += block_size) {
    const std::size_t count = std::min(block_size, n - start);
    StateBlock block;
    block.first = static_cast<std::int64_t>(start);
    block.gamma = part(s.gamma, start, count);
    block.mu = part(s.mu, start, count);
    block.energy = part(s.energy, start, count);
    block.contacts_changed = part(s.contacts_changed, start, count);
    analysis.accumulate(block);
  }
}

inline RunMeasures measure(const Series& s, const MuGrid& grid, const RunAnalysisSettings& settings,
                           std::size_t block_size = 1 << 20, std::vector<Slip>* slips = nullptr) {
  RunAnalysis analysis(grid, settings, slips);
  feed(analysis, s, block_size);
  return analysis.reduce();
}

}  // namespace pipeline::testing
