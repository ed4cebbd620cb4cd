#include "skt/skt.h"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include "common/error.h"

namespace hrc::skt {
namespace {

using detail::SktFactor;

std::string format_vector(const Eigen::Vector3d& v) {
  std::ostringstream s;
  s.precision(6);
  s << "[" << v.x() << ", " << v.y() << ", " << v.z() << "]";
  return s.str();
}

// Validates the SKT and factorises its covariance (paper 000 §III.B: each SKT is one
// Gaussian component of the GMM fitted to a work area).
SktFactor make_factor(const Skt& skt) {
  skt.validate();
  const Eigen::LLT<Eigen::Matrix3d> llt(skt.covariance);
  const Eigen::Matrix3d m =
      llt.matrixL().solve(Eigen::Matrix3d::Identity());  // lower triangular L^-1
  SktFactor f;
  f.mx = skt.mean.x();
  f.my = skt.mean.y();
  f.mz = skt.mean.z();
  f.l00 = m(0, 0);
  f.l10 = m(1, 0);
  f.l11 = m(1, 1);
  f.l20 = m(2, 0);
  f.l21 = m(2, 1);
  f.l22 = m(2, 2);
  f.r2 = skt.access_radius * skt.access_radius;
  return f;
}

// d^2 = |L^-1 (p - mean)|^2, the triangular product unrolled.
inline double squared_distance(const SktFactor& f, double x, double y, double z) {
  const double dx = x - f.mx;
  const double dy = y - f.my;
  const double dz = z - f.mz;
  const double u = f.l00 * dx;
  const double v = f.l10 * dx + f.l11 * dy;
  const double w = f.l20 * dx + f.l21 * dy + f.l22 * dz;
  return u * u + v * v + w * w;
}

void throw_non_finite_row(const Eigen::Ref<const RowMatrixX3d>& points,
                          Eigen::Index row) {
  const bool has_nan = points.row(row).array().isNaN().any();
  std::ostringstream s;
  s << "row " << row << " has " << (has_nan ? "NaN" : "an infinite value")
    << "; drop missing frames first";
  throw InputError(s.str());
}

// Points are processed in blocks: the block is transposed into x, y, z arrays so that the
// inner loops over points are simple and vectorisable, and each SKT's factor is loaded
// once per block.
constexpr Eigen::Index kBlock = 256;

struct Block {
  alignas(64) double x[kBlock];
  alignas(64) double y[kBlock];
  alignas(64) double z[kBlock];
};

// Loads rows [start, start + m) into b; throws naming the first non-finite row.
void load_block(const Eigen::Ref<const RowMatrixX3d>& points, Eigen::Index start,
                Eigen::Index m, Block& b) {
  const double* data = points.data();
  const Eigen::Index stride = points.outerStride();
  double check = 0.0;
  for (Eigen::Index i = 0; i < m; ++i) {
    const double* row = data + (start + i) * stride;
    b.x[i] = row[0];
    b.y[i] = row[1];
    b.z[i] = row[2];
    check += row[0] * 0.0 + row[1] * 0.0 + row[2] * 0.0;  // NaN iff a value is not finite
  }
  if (check != 0.0) {
    for (Eigen::Index i = 0; i < m; ++i) {
      if (!points.row(start + i).allFinite()) throw_non_finite_row(points, start + i);
    }
  }
}

}  // namespace

void Skt::validate() const {
  if (!mean.allFinite()) {
    throw ModelError("SKT mean " + format_vector(mean) +
                     " is not finite; refit the SKT or drop it from the cell model");
  }
  if (!covariance.allFinite()) {
    throw ModelError(
        "SKT covariance has non-finite entries; refit the SKT or drop it from the cell "
        "model");
  }
  const double scale = covariance.cwiseAbs().maxCoeff();
  if (!((covariance - covariance.transpose()).cwiseAbs().maxCoeff() <= 1e-9 * scale)) {
    std::ostringstream s;
    s << "SKT covariance is not symmetric:\n"
      << covariance << "\nuse (C + C^T) / 2 of a fitted covariance";
    throw ModelError(s.str());
  }
  const Eigen::LLT<Eigen::Matrix3d> llt(covariance);
  const bool pd = llt.info() == Eigen::Success &&
                  llt.matrixL().toDenseMatrix().diagonal().minCoeff() > 0.0;
  if (!pd) {
    std::ostringstream s;
    s << "SKT covariance is not positive definite (Cholesky failed):\n"
      << covariance
      << "\nfit it with a covariance floor (e.g. GaussianMixture reg_covar) or add a "
         "small "
         "multiple of the identity";
    throw ModelError(s.str());
  }
  if (!(std::isfinite(access_radius) && access_radius > 0.0)) {
    std::ostringstream s;
    s << "SKT access_radius must be a finite Mahalanobis distance > 0, got "
      << access_radius << "; a typical value is 2 to 3";
    throw ModelError(s.str());
  }
}

std::string Skt::to_string() const {
  std::ostringstream s;
  s.precision(6);
  s << "Skt(mean=" << format_vector(mean) << ", covariance=[";
  for (int r = 0; r < 3; ++r) {
    s << (r ? ", " : "") << format_vector(covariance.row(r).transpose());
  }
  s << "], access_radius=" << access_radius << ")";
  return s.str();
}

double Skt::mahalanobis(const Eigen::Vector3d& p) const {
  if (!p.allFinite()) {
    throw InputError("point " + format_vector(p) +
                     " is not finite; drop missing frames before testing access");
  }
  const SktFactor f = make_factor(*this);
  return std::sqrt(squared_distance(f, p.x(), p.y(), p.z()));
}

bool Skt::contains(const Eigen::Vector3d& p) const {
  if (!p.allFinite()) {
    throw InputError("point " + format_vector(p) +
                     " is not finite; drop missing frames before testing access");
  }
  const SktFactor f = make_factor(*this);
  return squared_distance(f, p.x(), p.y(), p.z()) <= f.r2;
}

SktSet::SktSet(std::vector<Skt> skts) : skts_(std::move(skts)) {
  factors_.reserve(skts_.size());
  for (std::size_t k = 0; k < skts_.size(); ++k) {
    try {
      factors_.push_back(make_factor(skts_[k]));
    } catch (const ModelError& e) {
      throw ModelError("SKT " + std::to_string(k) + ": " + e.what());
    }
  }
}

const Skt& SktSet::operator[](int k) const {
  if (k < 0 || k >= size()) {
    throw InputError("SKT index " + std::to_string(k) + " out of range: the set has " +
                     std::to_string(size()) + " SKTs");
  }
  return skts_[k];
}

Eigen::MatrixXd SktSet::mahalanobis(const Eigen::Ref<const RowMatrixX3d>& points) const {
  RowMatrixXd out(points.rows(), size());
  mahalanobis_into(points, out);
  return out;
}

void SktSet::mahalanobis_into(const Eigen::Ref<const RowMatrixX3d>& points,
                              Eigen::Ref<RowMatrixXd> out) const {
  const Eigen::Index n = points.rows();
  const int k_count = size();
  if (out.rows() != n || out.cols() != k_count) {
    throw InputError("mahalanobis output must be (" + std::to_string(n) + ", " +
                     std::to_string(k_count) + "), got (" + std::to_string(out.rows()) +
                     ", " + std::to_string(out.cols()) + ")");
  }
  Block b;
  alignas(64) double d[kBlock];
  for (Eigen::Index start = 0; start < n; start += kBlock) {
    const Eigen::Index m = std::min(kBlock, n - start);
    load_block(points, start, m, b);
    for (int k = 0; k < k_count; ++k) {
      const SktFactor f = factors_[k];
      for (Eigen::Index i = 0; i < m; ++i) {
        d[i] = std::sqrt(squared_distance(f, b.x[i], b.y[i], b.z[i]));
      }
      for (Eigen::Index i = 0; i < m; ++i) out(start + i, k) = d[i];
    }
  }
}

void SktSet::squared_mahalanobis(const Eigen::Vector3d& p,
                                 Eigen::Ref<Eigen::VectorXd> out) const {
  if (out.size() != size()) {
    throw InputError("squared_mahalanobis output must have " + std::to_string(size()) +
                     " entries, got " + std::to_string(out.size()));
  }
  for (int k = 0; k < size(); ++k) {
    out[k] = squared_distance(factors_[k], p.x(), p.y(), p.z());
  }
}

Eigen::VectorXi SktSet::access(const Eigen::Ref<const RowMatrixX3d>& points) const {
  Eigen::VectorXi out(points.rows());
  access_into(points, out);
  return out;
}

// paper 000 §III.B: the wrist accesses an SKT when it enters the SKT's area; where
// ellipsoids overlap, the nearest in Mahalanobis distance wins.
void SktSet::access_into(const Eigen::Ref<const RowMatrixX3d>& points,
                         Eigen::Ref<Eigen::VectorXi> out) const {
  const Eigen::Index n = points.rows();
  if (out.size() != n) {
    throw InputError("access output must have " + std::to_string(n) + " entries, got " +
                     std::to_string(out.size()));
  }
  Block b;
  alignas(64) double best[kBlock];
  alignas(64) double index[kBlock];  // double, so the select vectorises with best
  const int k_count = size();
  for (Eigen::Index start = 0; start < n; start += kBlock) {
    const Eigen::Index m = std::min(kBlock, n - start);
    load_block(points, start, m, b);
    for (Eigen::Index i = 0; i < m; ++i) {
      best[i] = std::numeric_limits<double>::infinity();
      index[i] = -1.0;
    }
    for (int k = 0; k < k_count; ++k) {
      const SktFactor f = factors_[k];
      const double kd = k;
      for (Eigen::Index i = 0; i < m; ++i) {
        const double d2 = squared_distance(f, b.x[i], b.y[i], b.z[i]);
        const bool take = (d2 <= f.r2) & (d2 < best[i]);
        best[i] = take ? d2 : best[i];
        index[i] = take ? kd : index[i];
      }
    }
    for (Eigen::Index i = 0; i < m; ++i) out[start + i] = static_cast<int>(index[i]);
  }
}

int SktSet::access(const Eigen::Vector3d& p) const {
  if (!p.allFinite()) {
    throw InputError("point " + format_vector(p) +
                     " is not finite; drop missing frames before testing access");
  }
  double best = std::numeric_limits<double>::infinity();
  int index = -1;
  for (int k = 0; k < size(); ++k) {
    const double d2 = squared_distance(factors_[k], p.x(), p.y(), p.z());
    if (d2 <= factors_[k].r2 && d2 < best) {
      best = d2;
      index = k;
    }
  }
  return index;
}

}  // namespace hrc::skt
