#include "sim/dynamics/contact_hessian.h"

#include <algorithm>
#include <cassert>
#include <cmath>

#include "sim/dynamics/simd_pair.h"
#include "sim/interaction/pair_loop.h"

#ifdef YS_SIMD_AVX2
#include <immintrin.h>
#endif

namespace sim {

// Column (p, b) of the lower triangle holds rows D p + b .. D p + D - 1 (the diagonal block),
// then D rows for each neighbor q > p in increasing q: the off-diagonal block H_qp.
template <int D>
void ContactHessian<D>::build_pattern(int n) {
  first_.assign(static_cast<std::size_t>(n) + 1, 0);
  for (const auto& [p, q] : keys_) ++first_[p + 1];
  for (int p = 0; p < n; ++p) first_[p + 1] += first_[p];
  const int dofs = D * n;
  long long nnz = 0;
  for (int p = 0; p < n; ++p) {
    const int upper = first_[p + 1] - first_[p];
    for (int b = 0; b < D; ++b) nnz += (D - b) + D * upper;
  }
  matrix_.resize(dofs, dofs);
  matrix_.resizeNonZeros(static_cast<Eigen::Index>(nnz));
  int* outer = matrix_.outerIndexPtr();
  int* inner = matrix_.innerIndexPtr();
  int k = 0;
  for (int p = 0; p < n; ++p) {
    for (int b = 0; b < D; ++b) {
      outer[D * p + b] = k;
      for (int a = b; a < D; ++a) inner[k++] = D * p + a;
      for (int e = first_[p]; e < first_[p + 1]; ++e) {
        const int q = static_cast<int>(keys_[e].second);
        for (int a = 0; a < D; ++a) inner[k++] = D * q + a;
      }
    }
  }
  outer[dofs] = k;
  assert(k == nnz);
}

// Iterative removal of particles with fewer than D + 1 touching pairs.
template <int D>
void ContactHessian<D>::find_rattlers(int n) {
  degree_.assign(n, 0);
  for (const auto& c : contacts_) {
    ++degree_[c.p];
    ++degree_[c.q];
  }
  adjacency_start_.assign(static_cast<std::size_t>(n) + 1, 0);
  for (int i = 0; i < n; ++i) adjacency_start_[i + 1] = adjacency_start_[i] + degree_[i];
  adjacency_.resize(static_cast<std::size_t>(adjacency_start_[n]));
  {
    std::vector<int> cursor(adjacency_start_.begin(), adjacency_start_.end() - 1);
    for (const auto& c : contacts_) {
      adjacency_[cursor[c.p]++] = c.q;
      adjacency_[cursor[c.q]++] = c.p;
    }
  }
  rattler_.assign(n, 0);
  queue_.clear();
  for (int i = 0; i < n; ++i) {
    if (degree_[i] < D + 1) {
      rattler_[i] = 1;
      queue_.push_back(static_cast<std::uint32_t>(i));
    }
  }
  for (std::size_t head = 0; head < queue_.size(); ++head) {
    const std::uint32_t i = queue_[head];
    for (int e = adjacency_start_[i]; e < adjacency_start_[i + 1]; ++e) {
      const std::uint32_t j = adjacency_[e];
      if (rattler_[j]) continue;
      if (--degree_[j] < D + 1) {
        rattler_[j] = 1;
        queue_.push_back(j);
      }
    }
  }
  rattlers_ = static_cast<int>(queue_.size());
}

template <int D>
void ContactHessian<D>::fill_lower() const {
  double* value = matrix_.valuePtr();
  const int* outer = matrix_.outerIndexPtr();
  std::fill(value, value + matrix_.nonZeros(), 0.0);
  for (int p = 0; p < size_; ++p) {
    for (int b = 0; b < D; ++b) value[outer[D * p + b]] = shift_;
  }
  for (std::size_t m = 0; m < contacts_.size(); ++m) {
    const Contact& ct = contacts_[m];
    const Mat<D>& k = contact_blocks_[m];
    const int rank = contact_keys_[m] - first_[ct.p];
    for (int b = 0; b < D; ++b) {
      const int col_p = outer[D * ct.p + b];
      const int col_q = outer[D * ct.q + b];
      for (int a = b; a < D; ++a) {
        value[col_p + (a - b)] += k(a, b);
        value[col_q + (a - b)] += k(a, b);
      }
      const int off = col_p + (D - b) + D * rank;
      for (int a = 0; a < D; ++a) value[off + a] -= k(a, b);
    }
  }
  lower_filled_ = true;
}

template <int D>
bool ContactHessian<D>::assemble(const Configuration<D>& c, const NeighborList<D>& list,
                                 double stiffness, double shift, bool stabilize_rattlers) {
  const int n = c.size();
  contacts_.clear();
  for_each_touching_pair(
      c, list, [&](std::uint32_t i, std::uint32_t j, const Vec<D>& d, double r2, double sigma) {
        if (i == j) return;
        const double r = std::sqrt(r2);
        if (i < j) {
          contacts_.push_back({i, j, d, r, sigma});
        } else {
          contacts_.push_back({j, i, -d, r, sigma});
        }
      });

  new_keys_.clear();
  new_keys_.reserve(contacts_.size());
  for (const auto& ct : contacts_) new_keys_.emplace_back(ct.p, ct.q);
  // The list's interior pairs, then its boundary pairs, each sorted: usually two sorted runs,
  // merged in linear time (a sort of the whole was 1.6% of a Newton run in 3D N = 512 at
  // p~ = 0.05 in `perf`, the merge 0.4%).
  const auto run = std::is_sorted_until(new_keys_.begin(), new_keys_.end());
  if (std::is_sorted(run, new_keys_.end())) {
    std::inplace_merge(new_keys_.begin(), run, new_keys_.end());
  } else {
    std::sort(new_keys_.begin(), new_keys_.end());
  }
  new_keys_.erase(std::unique(new_keys_.begin(), new_keys_.end()), new_keys_.end());
  const bool changed = size_ != n || new_keys_ != keys_;
  if (changed) {
    keys_.swap(new_keys_);
    size_ = n;
    build_pattern(n);
  }

  if (stabilize_rattlers) {
    find_rattlers(n);
  } else {
    rattler_.assign(n, 0);
    rattlers_ = 0;
  }

  blocks_.assign(keys_.size(), Mat<D>::Zero());
  contact_blocks_.resize(contacts_.size());
  contact_keys_.resize(contacts_.size());
  for (std::size_t m = 0; m < contacts_.size(); ++m) {
    const Contact& ct = contacts_[m];
    const Vec<D> u = ct.d / ct.r;
    Mat<D> k = stiffness * u * u.transpose();
    if (!rattler_[ct.p] && !rattler_[ct.q]) {
      const double tangential = stiffness * (ct.sigma - ct.r) / ct.r;
      k -= tangential * (Mat<D>::Identity() - u * u.transpose());
    }
    const auto begin = keys_.begin() + first_[ct.p];
    const auto end = keys_.begin() + first_[ct.p + 1];
    const int e =
        static_cast<int>(std::lower_bound(begin, end, std::make_pair(ct.p, ct.q)) - keys_.begin());
    assert(e < first_[ct.p + 1] && keys_[e].second == ct.q);
    blocks_[e] += k;
    contact_blocks_[m] = k;
    contact_keys_[m] = e;
  }
  lower_filled_ = false;
  shift_ = shift;
  if constexpr (D == 3) {
    padded_.assign(12 * blocks_.size(), 0.0);
    for (std::size_t e = 0; e < blocks_.size(); ++e) {
      for (int b = 0; b < 3; ++b) {
        for (int a = 0; a < 3; ++a) padded_[12 * e + 4 * b + a] = blocks_[e](a, b);
      }
    }
  }
  return changed;
}

namespace {

using simd::Pair;
using simd::splat;

// y += the pairs' terms (3D, vectors and blocks by columns of 4): with d = x_p - x_q, each
// element t(j) = (k(j, 0) d(0) + k(j, 1) d(1)) + k(j, 2) d(2), y_p(j) += t(j), y_q(j) -= t(j).
using Key = std::pair<std::uint32_t, std::uint32_t>;

void pairs_sse2(const Key* __restrict key, const double* __restrict block, std::size_t count,
                const double* __restrict x, double* __restrict y) {
  for (std::size_t e = 0; e < count; ++e) {
    const double* xp = x + 4 * key[e].first;
    const double* xq = x + 4 * key[e].second;
    const double* k = block + 12 * e;
    const double d0 = xp[0] - xq[0];
    const double d1 = xp[1] - xq[1];
    const double d2 = xp[2] - xq[2];
    const Pair t01 =
        (simd::load(k) * splat(d0) + simd::load(k + 4) * splat(d1)) + simd::load(k + 8) * splat(d2);
    const double t2 = (k[2] * d0 + k[6] * d1) + k[10] * d2;
    double* yp = y + 4 * key[e].first;
    double* yq = y + 4 * key[e].second;
    simd::store(yp, simd::load(yp) + t01);
    simd::store(yq, simd::load(yq) - t01);
    yp[2] += t2;
    yq[2] -= t2;
  }
}

#ifdef YS_SIMD_AVX2
[[gnu::target("avx2")]] void pairs_avx2(const Key* __restrict key, const double* __restrict block,
                                        std::size_t count, const double* __restrict x,
                                        double* __restrict y) {
  for (std::size_t e = 0; e < count;) {
    const std::uint32_t p = key[e].first;
    double* yp = y + 4 * p;
    const __m256d xp = _mm256_loadu_pd(x + 4 * p);
    __m256d sp = _mm256_loadu_pd(yp);
    for (; e < count && key[e].first == p; ++e) {
      double* yq = y + 4 * key[e].second;
      const double* k = block + 12 * e;
      const __m256d d = _mm256_sub_pd(xp, _mm256_loadu_pd(x + 4 * key[e].second));
      const __m256d t = _mm256_add_pd(
          _mm256_add_pd(_mm256_mul_pd(_mm256_loadu_pd(k), _mm256_permute4x64_pd(d, 0x00)),
                        _mm256_mul_pd(_mm256_loadu_pd(k + 4), _mm256_permute4x64_pd(d, 0x55))),
          _mm256_mul_pd(_mm256_loadu_pd(k + 8), _mm256_permute4x64_pd(d, 0xaa)));
      sp = _mm256_add_pd(sp, t);
      _mm256_storeu_pd(yq, _mm256_sub_pd(_mm256_loadu_pd(yq), t));
    }
    _mm256_storeu_pd(yp, sp);
  }
}
#endif

using PairsKernel = void (*)(const Key*, const double*, std::size_t, const double*, double*);

PairsKernel pairs_kernel(bool avx2) {
#ifdef YS_SIMD_AVX2
  if (avx2) return pairs_avx2;
#endif
  (void)avx2;
  return pairs_sse2;
}

}  // namespace

template <int D>
void ContactHessian<D>::use_avx2(bool on) {
  avx2_ = on && D == 3 && simd::cpu_has_avx2();
}

template <int D>
void ContactHessian<D>::multiply(const Eigen::VectorXd& x, Eigen::VectorXd& y) const {
  if constexpr (D == 2) {
    // A block (by columns) and a particle's two values each fill an SSE2 register; y_p kept in
    // one over the keys (p, q) that follow one another.
    const std::size_t count = keys_.size();
    y = shift_ * x;
    const double* const xs = x.data();
    double* const ys = y.data();
    const double* const k = blocks_.data()->data();
    for (std::size_t e = 0; e < count;) {
      const std::uint32_t p = keys_[e].first;
      const Pair xp = simd::load(xs + 2 * p);
      Pair sp = simd::load(ys + 2 * p);
      for (; e < count && keys_[e].first == p; ++e) {
        double* const yq = ys + 2 * keys_[e].second;
        const Pair d = xp - simd::load(xs + 2 * keys_[e].second);
        const Pair t =
            simd::load(k + 4 * e) * splat(d[0]) + simd::load(k + 4 * e + 2) * splat(d[1]);
        sp += t;
        simd::store(yq, simd::load(yq) - t);
      }
      simd::store(ys + 2 * p, sp);
    }
  } else {
    const std::size_t n = static_cast<std::size_t>(x.size()) / 3;
    // y starts 2 KB after x modulo 4 KB: two vectors allocated one after the other would start
    // a few bytes apart modulo 4 KB (N = 512: 16 KB each), and a load of x_p would wait for the
    // store to y_p before it (the processor compares only those bits before it knows the whole
    // address).
    const std::size_t gap = (4096 + 2048 - (8 * 4 * n) % 4096) % 4096 / 8;
    xy4_.resize(8 * n + gap);
    double* const x4 = xy4_.data();
    double* const y4 = x4 + 4 * n + gap;
    for (std::size_t i = 0; i < n; ++i) {
      for (int a = 0; a < 3; ++a) {
        x4[4 * i + a] = x[3 * i + a];
        y4[4 * i + a] = shift_ * x[3 * i + a];
      }
      x4[4 * i + 3] = 0.0;
      y4[4 * i + 3] = 0.0;
    }
    pairs_kernel(avx2_)(keys_.data(), padded_.data(), keys_.size(), x4, y4);
    y.resize(x.size());
    for (std::size_t i = 0; i < n; ++i) {
      for (int a = 0; a < 3; ++a) y[3 * i + a] = y4[4 * i + a];
    }
  }
}

template class ContactHessian<2>;
template class ContactHessian<3>;

}  // namespace sim
