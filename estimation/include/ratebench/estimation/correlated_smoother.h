#pragma once
// Fixed-interval smoothing when the process noise of a step and the
// measurement at its end are correlated.
//
// Model: x_k = Phi_k x_{k-1} + w_k, z_k = H_k x_k + v_k, with
// E[w_k v_k^T] = S_k (the same sensor noise drives the state over the step and
// is in the measurement at its end). The forward filter uses the exact
// correlated gain K = C Sinn^-1, C = P- H^T + S, Sinn = H P- H^T + R + H S +
// S^T H^T, and P+ = P- - C K^T.
//
// Derivation (the modified Bryson-Frazier form, which needs no inverse of a
// state covariance). The innovations are white, so the smoothed estimate is
// the filtered one plus its projection on every later innovation:
//   x_{k|N} = x_k+ + sum_{j>k} Cov(e_k+, nu_j) Sinn_j^-1 nu_j,  e = x - x_hat.
// e_{k+1}- = Phi_{k+1} e_k+ + w_{k+1}, and e_j+ = (I - K_j H_j) e_j- - K_j v_j,
// where w_{k+1}, v_j (j > k) are independent of e_k+ (the correlation S sits
// inside one step), so Cov(e_k+, e_j-) = P_k+ Phi_{k+1}^T (I - K_{k+1}
// H_{k+1})^T Phi_{k+2}^T ... and nu_j = H_j e_j- + v_j gives
//   x_{k|N} = x_k+ + P_k+ Phi_{k+1}^T mu_{k+1},
//   P_{k|N} = P_k+ - P_k+ Phi_{k+1}^T M_{k+1} Phi_{k+1} P_k+,
//   mu_j = H_j^T Sinn_j^-1 nu_j + (I - K_j H_j)^T Phi_{j+1}^T mu_{j+1},
//   M_j  = H_j^T Sinn_j^-1 H_j + (I - K_j H_j)^T Phi_{j+1}^T M_{j+1} Phi_{j+1} (I - K_j H_j),
// mu_{N+1} = 0, M_{N+1} = 0 (M_j is the covariance of mu_j: the innovations
// are independent). S enters through K and Sinn only, and no state
// covariance is inverted (the RTS form's P_{k|k}^-1 is nearly singular in a
// static alignment, where the azimuth and the east gyro bias are seen as one
// combination). Both forms need every step's gain to be the optimal one: a
// held gain leaves the estimate off the conditional mean and the later
// innovations correlated, so such steps are not handed to the smoother.
//
// Resets (an error-state filter moves its estimate into the nominal after each
// update): the stored x_post is relative to the new nominal, and the
// innovations were formed from it; the recursion works in each step's own
// coordinates.
//
// Solves Sinn (the innovation covariance, diagonally scaled LDLT, checked),
// and symmetrises every covariance. A failed factorisation or a non-finite
// result is an error, not a NaN.
#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <span>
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
Status smooth_correlated(std::span<const CorrelatedStep<N, M>> steps, std::vector<Eigen::Matrix<double, N, 1>>* xs,
                         std::vector<Eigen::Matrix<double, N, N>>* Ps) {
  using Vec = Eigen::Matrix<double, N, 1>;
  using Mat = Eigen::Matrix<double, N, N>;
  xs->assign(steps.size(), Vec::Zero());
  Ps->assign(steps.size(), Mat::Zero());
  Vec mu = Vec::Zero();  // mu_{i+1}, M_{i+1} as the loop reaches step i
  Mat Mi = Mat::Zero();
  for (size_t i = steps.size(); i-- > 0;) {
    const CorrelatedStep<N, M>& cur = steps[i];
    // Phi_{i+1}^T mu_{i+1} and Phi_{i+1}^T M_{i+1} Phi_{i+1} (zero past the last step).
    Vec a = Vec::Zero();
    Mat A = Mat::Zero();
    if (i + 1 < steps.size()) {
      const Mat& Phi = steps[i + 1].Phi;
      a = Phi.transpose() * mu;
      A = Phi.transpose() * Mi * Phi;
    }
    (*xs)[i] = cur.x_post + cur.P_post * a;
    const Mat P = cur.P_post - cur.P_post * A * cur.P_post;
    (*Ps)[i] = 0.5 * (P + P.transpose());
    if (!(*xs)[i].allFinite() || !(*Ps)[i].allFinite()) {
      return Error::bad_input("smoother: non-finite estimate at step " + std::to_string(i));
    }
    // Smoothing only adds data: a variance below zero or above the filtered
    // one is a broken recursion (a step whose gain was not optimal), never a
    // sigma to report.
    for (int j = 0; j < N; ++j) {
      const double pf = cur.P_post(j, j), ps = (*Ps)[i](j, j);
      if (ps < -1e-9 * pf || ps > pf * (1.0 + 1e-6) + 1e-300) {
        return Error::bad_input("smoother: the smoothed variance of state " + std::to_string(j) + " at step " +
                                std::to_string(i) + " is outside [0, the filtered one] (numerical breakdown)");
      }
    }
    Eigen::Matrix<double, M, 1> y;
    Eigen::Matrix<double, M, N> H_solved;
    if (!solve_spd<M, 1>(cur.Sinn, cur.nu, &y) || !solve_spd<M, N>(cur.Sinn, cur.H, &H_solved)) {
      return Error::bad_input("smoother: the innovation covariance of step " + std::to_string(i) +
                              " is not positive definite (numerical breakdown)");
    }
    const Mat IKH = Mat::Identity() - cur.K * cur.H;
    mu = cur.H.transpose() * y + IKH.transpose() * a;
    const Mat Mn = cur.H.transpose() * H_solved + IKH.transpose() * A * IKH;
    Mi = 0.5 * (Mn + Mn.transpose());
  }
  return Status::success();
}

}  // namespace ratebench::estimation
