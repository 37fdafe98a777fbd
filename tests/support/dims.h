// The dimensions typed tests run in: TYPED_TEST_SUITE(Suite, Dims), then TypeParam::value.
#pragma once

#include <gtest/gtest.h>

namespace sim {

template <int D>
struct Dim {
  static constexpr int value = D;
};
using Dims = ::testing::Types<Dim<2>, Dim<3>>;

}  // namespace sim
