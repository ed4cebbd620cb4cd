#include "skt/skt.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <Eigen/LU>
#include <cmath>
#include <limits>
#include <random>

#include "common/error.h"

namespace hrc::skt {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

Skt make_skt(const Eigen::Vector3d& mean, const Eigen::Matrix3d& covariance,
             double access_radius) {
  Skt s;
  s.mean = mean;
  s.covariance = covariance;
  s.access_radius = access_radius;
  return s;
}

// A random SKT: random rotation, axis lengths 2 cm .. 20 cm, radius 1 .. 3.
Skt random_skt(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> pos(-0.5, 0.5);
  std::uniform_real_distribution<double> axis(0.02, 0.2);
  std::uniform_real_distribution<double> radius(1.0, 3.0);
  std::normal_distribution<double> n(0.0, 1.0);
  const Eigen::Quaterniond q =
      Eigen::Quaterniond(n(rng), n(rng), n(rng), n(rng)).normalized();
  const Eigen::Matrix3d r = q.toRotationMatrix();
  const Eigen::Vector3d sd(axis(rng), axis(rng), axis(rng));
  Eigen::Matrix3d cov = r * sd.cwiseAbs2().asDiagonal() * r.transpose();
  cov = 0.5 * (cov + cov.transpose()).eval();
  return make_skt(Eigen::Vector3d(pos(rng), pos(rng), pos(rng)), cov, radius(rng));
}

double reference_mahalanobis(const Skt& s, const Eigen::Vector3d& p) {
  const Eigen::Vector3d d = p - s.mean;
  return std::sqrt(d.dot(s.covariance.inverse() * d));
}

TEST(SktTest, AxisAlignedKnownAnswers) {
  const Skt dut = make_skt({1, 2, 3}, Eigen::Vector3d(4.0, 1.0, 0.25).asDiagonal(), 1.0);
  EXPECT_DOUBLE_EQ(dut.mahalanobis({1, 2, 3}), 0.0);
  EXPECT_DOUBLE_EQ(dut.mahalanobis({3, 2, 3}), 1.0);    // 2 m along a 2 m sigma
  EXPECT_DOUBLE_EQ(dut.mahalanobis({1, 2, 3.5}), 1.0);  // 0.5 m along a 0.5 m sigma
  EXPECT_DOUBLE_EQ(dut.mahalanobis({3, 3, 3.5}), std::sqrt(3.0));
  EXPECT_DOUBLE_EQ(dut.mahalanobis({1, -1, 3}), 3.0);
  EXPECT_TRUE(dut.contains({3, 2, 3}));  // boundary counts as inside
  EXPECT_FALSE(dut.contains({3, 3, 3.5}));
}

TEST(SktTest, RotatedKnownAnswers) {
  // Sigma = [[2,1,0],[1,2,0],[0,0,1]], Sigma^-1 = [[2,-1,0],[-1,2,0],[0,0,3]] / 3.
  Eigen::Matrix3d cov;
  cov << 2, 1, 0, 1, 2, 0, 0, 0, 1;
  const Skt dut = make_skt(Eigen::Vector3d::Zero(), cov, 1.0);
  EXPECT_NEAR(dut.mahalanobis({1, 0, 0}), std::sqrt(2.0 / 3.0), 1e-15);
  EXPECT_NEAR(dut.mahalanobis({1, 1, 0}), std::sqrt(2.0 / 3.0), 1e-15);
  EXPECT_NEAR(dut.mahalanobis({1, -1, 0}), std::sqrt(2.0), 1e-15);
  EXPECT_NEAR(dut.mahalanobis({0, 0, 2}), 2.0, 1e-15);
  EXPECT_TRUE(dut.contains({1, 1, 0}));
  EXPECT_FALSE(dut.contains({1, -1, 0}));

  // Rotated by 30 deg about z with sigmas 0.3, 0.1, 0.05 m: along the principal axes the
  // distance is the number of sigmas.
  const Eigen::Matrix3d r =
      Eigen::AngleAxisd(M_PI / 6, Eigen::Vector3d::UnitZ()).matrix();
  const Skt rotated =
      make_skt({0.1, 0.2, 0.3},
               r * Eigen::Vector3d(0.09, 0.01, 0.0025).asDiagonal() * r.transpose(), 2.0);
  EXPECT_NEAR(rotated.mahalanobis(rotated.mean + r.col(0) * 0.3), 1.0, 1e-12);
  EXPECT_NEAR(rotated.mahalanobis(rotated.mean + r.col(1) * 0.2), 2.0, 1e-12);
  EXPECT_NEAR(rotated.mahalanobis(rotated.mean + r.col(2) * 0.15), 3.0, 1e-12);
  EXPECT_TRUE(rotated.contains(rotated.mean + r.col(1) * 0.19));
  EXPECT_FALSE(rotated.contains(rotated.mean + r.col(1) * 0.21));
  // 0.2 m along the cell's y axis is (0.2 sin 30, 0.2 cos 30, 0) = (0.1, 0.1 sqrt 3, 0)
  // in the principal frame: d^2 = (0.1 / 0.3)^2 + (0.1 sqrt 3 / 0.1)^2 = 1/9 + 3.
  EXPECT_NEAR(rotated.mahalanobis(rotated.mean + Eigen::Vector3d(0, 0.2, 0)),
              std::sqrt(1.0 / 9.0 + 3.0), 1e-12);
}

TEST(SktTest, ValidateRejectsBadModels) {
  const Skt good = make_skt({0, 0, 0}, Eigen::Matrix3d::Identity(), 2.0);
  EXPECT_NO_THROW(good.validate());

  Skt dut = good;
  dut.covariance = Eigen::Vector3d(1, -1, 1).asDiagonal();
  try {
    dut.validate();
    FAIL() << "non-PD covariance accepted";
  } catch (const ModelError& e) {
    EXPECT_NE(std::string(e.what()).find("not positive definite"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("reg_covar"), std::string::npos);
  }
  dut.covariance = Eigen::Vector3d(1, 0, 1).asDiagonal();  // singular
  EXPECT_THROW(dut.validate(), ModelError);
  dut.covariance << 1, 0.5, 0, 0, 1, 0, 0, 0, 1;  // not symmetric
  EXPECT_THROW(dut.validate(), ModelError);
  dut.covariance = Eigen::Matrix3d::Identity();
  dut.covariance(1, 1) = kNaN;
  EXPECT_THROW(dut.validate(), ModelError);

  dut = good;
  dut.mean.y() = kNaN;
  EXPECT_THROW(dut.validate(), ModelError);
  for (const double r : {0.0, -1.0, kNaN, std::numeric_limits<double>::infinity()}) {
    dut = good;
    dut.access_radius = r;
    EXPECT_THROW(dut.validate(), ModelError) << r;
  }
  EXPECT_THROW(dut.mahalanobis({0, 0, 0}), ModelError);
  EXPECT_THROW(good.mahalanobis({kNaN, 0, 0}), InputError);
  EXPECT_THROW(good.contains({0, kNaN, 0}), InputError);
}

TEST(SktTest, ToStringNamesFields) {
  const Skt dut = make_skt({0.5, 0, 0}, Eigen::Matrix3d::Identity(), 2.5);
  const std::string s = dut.to_string();
  EXPECT_NE(s.find("Skt(mean=[0.5, 0, 0]"), std::string::npos) << s;
  EXPECT_NE(s.find("access_radius=2.5"), std::string::npos) << s;
}

TEST(SktSetTest, ConstructorNamesBadSkt) {
  std::vector<Skt> skts(3, make_skt({0, 0, 0}, Eigen::Matrix3d::Identity(), 1.0));
  skts[2].covariance(0, 0) = -1.0;
  try {
    SktSet dut(skts);
    FAIL() << "bad SKT accepted";
  } catch (const ModelError& e) {
    EXPECT_EQ(std::string(e.what()).rfind("SKT 2: ", 0), 0u) << e.what();
  }
  const SktSet dut(std::vector<Skt>(2, skts[0]));
  EXPECT_EQ(dut.size(), 2);
  EXPECT_EQ(dut[1].access_radius, 1.0);
  EXPECT_THROW(dut[2], InputError);
  EXPECT_THROW(dut[-1], InputError);
}

TEST(SktSetTest, NaNRowIsNamed) {
  const SktSet dut({make_skt({0, 0, 0}, Eigen::Matrix3d::Identity(), 1.0)});
  RowMatrixX3d points = RowMatrixX3d::Zero(300, 3);
  points(12, 1) = kNaN;
  points(200, 0) = kNaN;
  try {
    dut.access(points);
    FAIL() << "NaN accepted";
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()).rfind("row 12 has NaN", 0), 0u) << e.what();
    EXPECT_NE(std::string(e.what()).find("drop missing frames first"), std::string::npos);
  }
  points(12, 1) = 0.0;
  try {
    dut.mahalanobis(points);
    FAIL() << "NaN accepted";
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()).rfind("row 200 has NaN", 0), 0u) << e.what();
  }
  points(200, 0) = std::numeric_limits<double>::infinity();
  EXPECT_THROW(dut.access(points), InputError);
  EXPECT_THROW(dut.access(Eigen::Vector3d(0, kNaN, 0)), InputError);
}

TEST(SktSetTest, TieBreakingToNearest) {
  // Two unit spheres 1 m apart, radius 1: the overlap goes to the nearer centre.
  const SktSet dut({make_skt({0, 0, 0}, Eigen::Matrix3d::Identity(), 1.0),
                    make_skt({1, 0, 0}, Eigen::Matrix3d::Identity(), 1.0)});
  EXPECT_EQ(dut.access(Eigen::Vector3d(0.4, 0, 0)), 0);
  EXPECT_EQ(dut.access(Eigen::Vector3d(0.6, 0, 0)), 1);
  EXPECT_EQ(dut.access(Eigen::Vector3d(0.5, 0, 0)), 0);  // exact tie: the lower index
  EXPECT_EQ(dut.access(Eigen::Vector3d(-1.5, 0, 0)), -1);

  // A small SKT inside a wide one: the nearer in Mahalanobis terms wins.
  const SktSet nested({make_skt({0, 0, 0}, Eigen::Matrix3d::Identity() * 0.01, 1.0),
                       make_skt({0.3, 0, 0}, Eigen::Matrix3d::Identity(), 3.0)});
  // d0 = 1.5 (> r0 = 1), d1 = 0.15: SKT 1 is nearer and contains it.
  EXPECT_EQ(nested.access(Eigen::Vector3d(0.15, 0, 0)), 1);
  // d0 = 0.5, d1 = 0.25: both contain it, SKT 1 is nearer.
  EXPECT_EQ(nested.access(Eigen::Vector3d(0.05, 0, 0)), 1);
  const SktSet tight({make_skt({0, 0, 0}, Eigen::Matrix3d::Identity() * 0.01, 1.0),
                      make_skt({3, 0, 0}, Eigen::Matrix3d::Identity(), 4.0)});
  // Nearest among the SKTs that contain the point: a wide SKT with a big radius wins over
  // a nearer (in Mahalanobis terms) SKT whose radius does not reach the point.
  // d0 = 0.5, d1 = 2.95: both contain it, SKT 0 nearer.
  EXPECT_EQ(tight.access(Eigen::Vector3d(0.05, 0, 0)), 0);
  // d0 = 1.5 (outside), d1 = 2.85: only SKT 1 contains it although SKT 0 is nearer.
  EXPECT_EQ(tight.access(Eigen::Vector3d(0.15, 0, 0)), 1);
}

TEST(SktSetTest, EmptySetAccessesNothing) {
  const SktSet dut({});
  EXPECT_EQ(dut.size(), 0);
  const RowMatrixX3d points = RowMatrixX3d::Random(10, 3);
  EXPECT_TRUE((dut.access(points).array() == -1).all());
  EXPECT_EQ(dut.mahalanobis(points).cols(), 0);
  EXPECT_EQ(dut.access(Eigen::Vector3d(0, 0, 0)), -1);
}

// Seeded sweep: batch == single (bitwise), == Skt::mahalanobis (bitwise), == a
// brute-force inverse (to rounding), and access == the rule applied to the reference
// distances.
TEST(SktSetTest, BatchEqualsSingleRandomSweep) {
  std::mt19937_64 rng(20261212);
  std::uniform_real_distribution<double> pos(-0.8, 0.8);
  std::uniform_int_distribution<int> k_count(1, 16);
  // Sizes across the 256-point block boundary.
  for (const int n : {0, 1, 255, 256, 257, 1000}) {
    for (int rep = 0; rep < 5; ++rep) {
      std::vector<Skt> skts;
      const int k = k_count(rng);
      for (int j = 0; j < k; ++j) skts.push_back(random_skt(rng));
      const SktSet dut(skts);
      RowMatrixX3d points(n, 3);
      for (int i = 0; i < n; ++i) {
        // Half the points near an SKT mean so that many are inside.
        if (i % 2 == 0) {
          points.row(i) = skts[i % k].mean.transpose() +
                          0.1 * Eigen::RowVector3d(pos(rng), pos(rng), pos(rng));
        } else {
          points.row(i) << pos(rng), pos(rng), pos(rng);
        }
      }
      const Eigen::MatrixXd d = dut.mahalanobis(points);
      const Eigen::VectorXi a = dut.access(points);
      ASSERT_EQ(d.rows(), n);
      ASSERT_EQ(d.cols(), k);
      ASSERT_EQ(a.size(), n);
      int inside = 0;
      for (int i = 0; i < n; ++i) {
        const Eigen::Vector3d p = points.row(i).transpose();
        ASSERT_EQ(a[i], dut.access(p)) << "row " << i;
        int expected = -1;
        double best = std::numeric_limits<double>::infinity();
        for (int j = 0; j < k; ++j) {
          ASSERT_EQ(d(i, j), skts[j].mahalanobis(p));
          const double ref = reference_mahalanobis(skts[j], p);
          ASSERT_NEAR(d(i, j), ref, 1e-9 * (1 + ref));
          if (d(i, j) <= skts[j].access_radius && d(i, j) < best) {
            best = d(i, j);
            expected = j;
          }
        }
        ASSERT_EQ(a[i], expected) << "row " << i;
        if (a[i] >= 0) {
          ++inside;
          ASSERT_TRUE(skts[a[i]].contains(p));
        }
      }
      if (n >= 256) {
        EXPECT_GT(inside, n / 10);
      }
    }
  }
}

TEST(SktSetTest, StridedInputAndOutputSizeChecks) {
  std::mt19937_64 rng(7);
  std::vector<Skt> skts;
  for (int j = 0; j < 4; ++j) skts.push_back(random_skt(rng));
  const SktSet dut(skts);
  // Every other row of a bigger matrix: a Ref with an outer stride of 6.
  RowMatrixX3d big = 0.3 * RowMatrixX3d::Random(600, 3);
  Eigen::Map<const RowMatrixX3d, 0, Eigen::OuterStride<>> strided(
      big.data(), 300, 3, Eigen::OuterStride<>(6));
  const RowMatrixX3d copy = strided;
  EXPECT_EQ(dut.access(strided), dut.access(copy));
  EXPECT_EQ(dut.mahalanobis(strided), dut.mahalanobis(copy));

  Eigen::VectorXi wrong(299);
  EXPECT_THROW(dut.access_into(copy, wrong), InputError);
  RowMatrixXd wrong_d(300, 3);
  EXPECT_THROW(dut.mahalanobis_into(copy, wrong_d), InputError);
}

}  // namespace
}  // namespace hrc::skt
