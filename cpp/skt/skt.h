#pragma once
/// @file Spatial-Knowledge-Tags (SKTs): 3D Gaussian ellipsoids placed on the worker's
/// work areas, and the access test "the right wrist is inside the SKT" (paper 000
/// §III.B).

#include <Eigen/Core>
#include <string>
#include <vector>

namespace hrc::skt {

/// (N, 3) points, row-major so that a C-contiguous numpy (N, 3) float64 array maps onto
/// it without a copy. Rows are points in the cell frame [m].
using RowMatrixX3d = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;

/// (N, K) row-major matrix, the layout numpy uses for a C-contiguous (N, K) array.
using RowMatrixXd =
    Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

/// One Spatial-Knowledge-Tag: a 3D Gaussian ellipsoid N(mean, covariance) from the GMM
/// fit of a work area (paper 000 §III.B). The wrist accesses it when its Mahalanobis
/// distance to the mean is at most access_radius.
struct Skt {
  /// Centre of the ellipsoid, cell frame [m].
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  /// Covariance of the Gaussian [m^2]; symmetric positive definite.
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Identity();
  /// Access radius as a Mahalanobis distance [-] (e.g. 2 = "within two sigma").
  double access_radius = 1.0;

  /// Throws hrc::ModelError unless mean and covariance are finite, the covariance is
  /// symmetric positive definite (Cholesky succeeds) and access_radius > 0.
  void validate() const;
  /// One-line description, e.g. "Skt(mean=[0.1, 0.2, 0.3], covariance=[[...]], ...)".
  std::string to_string() const;
  /// Mahalanobis distance sqrt((p - mean)^T covariance^-1 (p - mean)) [-] of point p [m].
  /// Factorises the covariance on every call; use SktSet for many points.
  /// Throws hrc::InputError if p is not finite, hrc::ModelError if the SKT is invalid.
  double mahalanobis(const Eigen::Vector3d& p) const;
  /// True when mahalanobis(p) <= access_radius (the boundary counts as inside).
  bool contains(const Eigen::Vector3d& p) const;
};

namespace detail {
/// Lower-triangular inverse Cholesky factor M = L^-1 of an SKT (covariance = L L^T), so
/// that d^2 = |M (p - mean)|^2, plus the squared access radius. Shared by Skt and SktSet
/// so both give bitwise the same distances.
struct SktFactor {
  double mx, my, mz;                    ///< mean [m]
  double l00, l10, l11, l20, l21, l22;  ///< M, row by row [1/m]
  double r2;                            ///< access_radius^2 [-]
};
}  // namespace detail

/// A fixed set of SKTs with the inverse Cholesky factors precomputed, for fast single and
/// batch access tests. Index k in [0, size()) is the SKT's index in the cell model.
class SktSet {
 public:
  /// Validates every SKT (hrc::ModelError naming the index of a bad one) and precomputes
  /// the inverse Cholesky factor of each covariance. An empty set is allowed: no point
  /// accesses anything.
  explicit SktSet(std::vector<Skt> skts);

  /// Number of SKTs K.
  int size() const { return static_cast<int>(skts_.size()); }
  /// SKT k; throws hrc::InputError if k is out of range.
  const Skt& operator[](int k) const;
  /// All SKTs in index order.
  const std::vector<Skt>& skts() const { return skts_; }

  /// (N, K) Mahalanobis distances [-] of each point [m] to each SKT.
  /// Throws hrc::InputError naming the first row that is not finite.
  Eigen::MatrixXd mahalanobis(const Eigen::Ref<const RowMatrixX3d>& points) const;
  /// As mahalanobis(points), written into out, which must be (N, K).
  void mahalanobis_into(const Eigen::Ref<const RowMatrixX3d>& points,
                        Eigen::Ref<RowMatrixXd> out) const;
  /// Squared Mahalanobis distances [-] of one finite point p [m] to each SKT, into out
  /// (size K). No finiteness check: the caller has checked p.
  void squared_mahalanobis(const Eigen::Vector3d& p,
                           Eigen::Ref<Eigen::VectorXd> out) const;

  /// (N,) index of the accessed SKT for each point, or -1: among SKTs whose ellipsoid
  /// contains the point, the one with the smallest Mahalanobis distance (ties go to the
  /// lower index). Throws hrc::InputError naming the first row that is not finite.
  Eigen::VectorXi access(const Eigen::Ref<const RowMatrixX3d>& points) const;
  /// As access(points), written into out, which must have N entries.
  void access_into(const Eigen::Ref<const RowMatrixX3d>& points,
                   Eigen::Ref<Eigen::VectorXi> out) const;
  /// Index of the SKT accessed by point p [m], or -1. Same rule as the batch version and
  /// bitwise the same distances.
  int access(const Eigen::Vector3d& p) const;
  /// Resolves the two overloads above for any other Eigen expression: a column vector is
  /// one point (returns int), anything else is (N, 3) points (returns Eigen::VectorXi).
  template <typename Derived>
  auto access(const Eigen::MatrixBase<Derived>& points) const {
    if constexpr (Derived::ColsAtCompileTime == 1) {
      return access(Eigen::Vector3d(points));
    } else {
      return access(Eigen::Ref<const RowMatrixX3d>(points));
    }
  }

 private:
  std::vector<Skt> skts_;
  std::vector<detail::SktFactor> factors_;
};

}  // namespace hrc::skt
