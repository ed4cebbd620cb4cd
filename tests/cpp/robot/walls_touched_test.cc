#include <gtest/gtest.h>

#include "common/error.h"
#include "robot/kinematics.h"
#include "robot/scara_world.h"

namespace hrc::robot {
namespace {

// Home pose: tool at (0, 0.90) in the arm plane z = 0.95, pointing +y; link 3 (0.10 m
// long, 0.06 wide) ends at the tool point.
class WallsTouched : public ::testing::Test {
 protected:
  ScaraWorld dut_;
  Eigen::Vector3d home_ = home_joint_angles(ScaraParams{});
};

TEST_F(WallsTouched, WallAtTheToolIsTouchedAndAwayIsNot) {
  dut_.add_wall(Eigen::Vector3d(0.0, 0.90, 0.95), Eigen::Vector3d(0.02, 0.02, 0.05));
  EXPECT_EQ(dut_.walls_touched(home_), (std::vector<int>{0}));
  Eigen::Vector3d turned = home_;
  turned(0) += 1.5;  // swing the whole arm away
  EXPECT_TRUE(dut_.walls_touched(turned).empty());
  // The query leaves the joint state alone.
  EXPECT_LT((dut_.q() - home_).norm(), 1e-12);
}

TEST_F(WallsTouched, MarginAndLoadReachBeyondTheTool) {
  // A wall whose near face is 5 mm beyond the tool point along +y.
  dut_.add_wall(Eigen::Vector3d(0.0, 0.925, 0.95), Eigen::Vector3d(0.05, 0.02, 0.05));
  EXPECT_TRUE(dut_.walls_touched(home_, 0.0).empty());
  EXPECT_EQ(dut_.walls_touched(home_, 0.01), (std::vector<int>{0}));
  EXPECT_TRUE(dut_.walls_touched(home_, 0.004).empty());
  // A 0.10 m bar carried ahead of the tool reaches into the wall.
  const ToolLoad bar{Eigen::Vector3d(0.05, 0.01, 0.02), Eigen::Vector3d(0.05, 0, 0)};
  EXPECT_EQ(dut_.walls_touched(home_, 0.0, bar), (std::vector<int>{0}));
  EXPECT_THROW(dut_.walls_touched(home_, -0.05, bar), InputError);
}

}  // namespace
}  // namespace hrc::robot
