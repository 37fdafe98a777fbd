#include "sim/observe/contacts.h"

#include <algorithm>
#include <cmath>

#include "sim/interaction/pair_loop.h"

namespace sim {

template <int D>
std::vector<std::uint64_t> contact_keys(const Configuration<D>& c, const NeighborList<D>& list,
                                        double min_overlap) {
  std::vector<std::uint64_t> keys;
  const auto n = static_cast<std::uint64_t>(c.size());
  for_each_touching_pair(
      c, list, [&](std::uint32_t i, std::uint32_t j, const Vec<D>&, double r2, double sigma) {
        if (sigma - std::sqrt(r2) > min_overlap * sigma) {
          keys.push_back(std::min(i, j) * n + std::max(i, j));
        }
      });
  std::sort(keys.begin(), keys.end());
  keys.erase(std::unique(keys.begin(), keys.end()), keys.end());
  return keys;
}

ContactStats contact_statistics(int n_particles, int dimension,
                                const std::vector<std::uint64_t>& keys) {
  const auto n = static_cast<std::uint64_t>(n_particles);
  // Adjacency in CSR form.
  std::vector<int> degree(n_particles, 0);
  for (auto k : keys) {
    ++degree[k / n];
    ++degree[k % n];
  }
  std::vector<int> start(n_particles + 1, 0);
  for (int i = 0; i < n_particles; ++i) start[i + 1] = start[i] + degree[i];
  std::vector<int> neighbors(start.back());
  {
    std::vector<int> fill(start.begin(), start.end() - 1);
    for (auto k : keys) {
      const int i = static_cast<int>(k / n);
      const int j = static_cast<int>(k % n);
      neighbors[fill[i]++] = j;
      neighbors[fill[j]++] = i;
    }
  }
  std::vector<char> rattler(n_particles, 0);
  std::vector<int> stack;
  for (int i = 0; i < n_particles; ++i) {
    if (degree[i] < dimension + 1) {
      rattler[i] = 1;
      stack.push_back(i);
    }
  }
  while (!stack.empty()) {
    const int i = stack.back();
    stack.pop_back();
    for (int p = start[i]; p < start[i + 1]; ++p) {
      const int j = neighbors[p];
      if (rattler[j]) continue;
      if (--degree[j] < dimension + 1) {
        rattler[j] = 1;
        stack.push_back(j);
      }
    }
  }
  ContactStats s;
  for (int i = 0; i < n_particles; ++i) s.rattlers += rattler[i];
  for (auto k : keys) {
    if (!rattler[k / n] && !rattler[k % n]) ++s.contacts;
  }
  const long long m = n_particles - s.rattlers;
  if (m > 0) {
    s.contact_number = 2.0 * static_cast<double>(s.contacts) / static_cast<double>(m);
    s.isostatic_contact_number =
        2.0 * static_cast<double>(dimension * m - dimension + 1) / static_cast<double>(m);
  }
  return s;
}

ContactChanges contact_changes(const std::vector<std::uint64_t>& before,
                               const std::vector<std::uint64_t>& after) {
  ContactChanges c;
  std::size_t a = 0;
  std::size_t b = 0;
  while (a < before.size() || b < after.size()) {
    if (b == after.size() || (a < before.size() && before[a] < after[b])) {
      ++c.broken;
      ++a;
    } else if (a == before.size() || after[b] < before[a]) {
      ++c.made;
      ++b;
    } else {
      ++a;
      ++b;
    }
  }
  return c;
}

template std::vector<std::uint64_t> contact_keys<2>(const Configuration<2>&, const NeighborList<2>&,
                                                    double);
template std::vector<std::uint64_t> contact_keys<3>(const Configuration<3>&, const NeighborList<3>&,
                                                    double);

}  // namespace sim
