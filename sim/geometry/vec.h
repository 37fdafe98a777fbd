// Small fixed-size vectors and matrices for D = 2 or 3, on Eigen.
#pragma once

#include <Eigen/Core>

namespace sim {

template <int D>
using Vec = Eigen::Matrix<double, D, 1>;

template <int D>
using Mat = Eigen::Matrix<double, D, D>;

}  // namespace sim
