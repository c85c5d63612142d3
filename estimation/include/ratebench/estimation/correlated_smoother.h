#pragma once
// Rauch-Tung-Striebel smoothing when the process noise of a step and the
// measurement at its end are correlated.
//
// Model: x_k = Phi_k x_{k-1} + w_k, z_k = H_k x_k + v_k, with
// E[w_k v_k^T] = S_k (the same sensor noise drives the state over the step and
// is in the measurement at its end). The forward filter uses the exact
// correlated gain K = (P- H^T + S) Sinn^-1, Sinn = H P- H^T + R + H S + S^T H^T.
//
// Derivation. Given x_k and the data to k, x_{k-1} is independent of the data
// after k (w_{k+1}, v_{k+1}, ... are independent of it), but NOT of z_k given
// x_k alone (v_k is correlated with w_k = x_k - Phi x_{k-1}); the plain RTS
// recursion, which conditions on x_k and the data to k-1, drops that. So
//   x_{k-1|N} = x_{k-1|k} + G (x_{k|N} - x_{k|k})
//   P_{k-1|N} = P_{k-1|k} + G (P_{k|N} - P_{k|k}) G^T
// with the one-step lag estimate (x_{k-1} given the data to k)
//   x_{k-1|k} = x_{k-1} + P_{k-1} Phi^T H^T Sinn^-1 nu
//   P_{k-1|k} = P_{k-1} - P_{k-1} Phi^T H^T Sinn^-1 H Phi P_{k-1}
// and G = Cov(x_{k-1}, x_k | data to k) P_{k|k}^-1 = P_{k-1} Phi^T (I - K H)^T P_{k|k}^-1.
// With S = 0, (I - K H)^T P_{k|k}^-1 = (P-)^-1 and this is the plain RTS.
//
// Resets (an error-state filter moves its estimate into the nominal after each
// update): `reset` is what step k moved, so the stored x_post is relative to
// the new nominal; the recursion works in each step's own coordinates.
//
// Solves, never inverts (Cholesky-type LDLT on the diagonally scaled matrix,
// checked), and symmetrises every covariance. A failed factorisation or a
// non-finite result is an error, not a NaN.

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <string>
#include <vector>

#include "ratebench/core/result.h"

namespace ratebench::estimation {

template <int N, int M>
struct CorrelatedStep {
  Eigen::Matrix<double, N, N> Phi;     // from the previous step to this one
  Eigen::Matrix<double, N, M> K;       // the gain the filter applied
  Eigen::Matrix<double, M, N> H;       // zero rows for measurements not used
  Eigen::Matrix<double, M, 1> nu;      // innovation
  Eigen::Matrix<double, M, M> Sinn;    // its covariance
  Eigen::Matrix<double, N, 1> x_post;  // after the update and the reset (relative to the new nominal)
  Eigen::Matrix<double, N, N> P_post;
};

// x = A^-1 b for a symmetric positive (semi)definite A, solved on the
// diagonally scaled matrix (the azimuth / east-gyro-bias block is badly
// scaled); false when the factorisation fails or the result is not finite.
template <int N, int C>
bool solve_spd(const Eigen::Matrix<double, N, N>& A, const Eigen::Matrix<double, N, C>& b,
               Eigen::Matrix<double, N, C>* x) {
  Eigen::Matrix<double, N, 1> d;
  for (int i = 0; i < A.rows(); ++i) {
    if (!(A(i, i) > 0.0) || !std::isfinite(A(i, i))) return false;
    d[i] = 1.0 / std::sqrt(A(i, i));
  }
  const Eigen::Matrix<double, N, N> As = d.asDiagonal() * A * d.asDiagonal();
  Eigen::LDLT<Eigen::Matrix<double, N, N>> ldlt(As);
  if (ldlt.info() != Eigen::Success || !ldlt.isPositive()) return false;
  *x = d.asDiagonal() * ldlt.solve(Eigen::Matrix<double, N, C>(d.asDiagonal() * b));
  return x->allFinite();
}

// Smoothed x and P at every step (each relative to its step's nominal).
template <int N, int M>
Status smooth_correlated(const std::vector<CorrelatedStep<N, M>>& steps, std::vector<Eigen::Matrix<double, N, 1>>* xs,
                         std::vector<Eigen::Matrix<double, N, N>>* Ps) {
  using Vec = Eigen::Matrix<double, N, 1>;
  using Mat = Eigen::Matrix<double, N, N>;
  xs->assign(steps.size(), Vec::Zero());
  Ps->assign(steps.size(), Mat::Zero());
  if (steps.empty()) return Status::success();
  xs->back() = steps.back().x_post;
  Ps->back() = steps.back().P_post;
  for (size_t i = steps.size() - 1; i-- > 0;) {
    const CorrelatedStep<N, M>& cur = steps[i];
    const CorrelatedStep<N, M>& nxt = steps[i + 1];
    const Mat PhiP = nxt.Phi * cur.P_post;  // Phi P_{k-1}
    Eigen::Matrix<double, M, 1> y;
    Eigen::Matrix<double, M, N> HPhiP_solved;
    const Eigen::Matrix<double, M, N> HPhiP = nxt.H * PhiP;
    if (!solve_spd<M, 1>(nxt.Sinn, nxt.nu, &y) || !solve_spd<M, N>(nxt.Sinn, HPhiP, &HPhiP_solved)) {
      return Error::bad_input("smoother: the innovation covariance of step " + std::to_string(i + 1) +
                              " is not positive definite (numerical breakdown)");
    }
    const Vec x_lag = cur.x_post + HPhiP.transpose() * y;
    const Mat P_lag = cur.P_post - HPhiP.transpose() * HPhiP_solved;
    // G^T = P_{k|k}^-1 (I - K H) Phi P_{k-1}
    const Mat cross_t = (Mat::Identity() - nxt.K * nxt.H) * PhiP;
    Mat Gt;
    if (!solve_spd<N, N>(nxt.P_post, cross_t, &Gt)) {
      return Error::bad_input("smoother: the filtered covariance of step " + std::to_string(i + 1) +
                              " is not positive definite (numerical breakdown)");
    }
    (*xs)[i] = x_lag + Gt.transpose() * ((*xs)[i + 1] - nxt.x_post);
    const Mat P = P_lag + Gt.transpose() * ((*Ps)[i + 1] - nxt.P_post) * Gt;
    (*Ps)[i] = 0.5 * (P + P.transpose());
    if (!(*xs)[i].allFinite() || !(*Ps)[i].allFinite()) {
      return Error::bad_input("smoother: non-finite estimate at step " + std::to_string(i));
    }
  }
  return Status::success();
}

}  // namespace ratebench::estimation
