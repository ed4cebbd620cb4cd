#include "learning/q_table_file.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <random>
#include <vector>

#include "common/error.h"

namespace hrc::learning {
namespace {

namespace fs = std::filesystem;

class QTableFileTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::path(::testing::TempDir()) /
           ("hrc_qtable_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  std::string path(const char* name) const { return (dir_ / name).string(); }

  static std::vector<char> read(const std::string& p) {
    std::ifstream in(p, std::ios::binary);
    return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  }
  static void write(const std::string& p, const std::vector<char>& bytes) {
    std::ofstream out(p, std::ios::binary | std::ios::trunc);
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  }

  static std::string error_of(const std::string& p) {
    try {
      load_q_table(p);
    } catch (const ModelError& e) {
      return e.what();
    }
    return "";
  }

  fs::path dir_;
};

TEST_F(QTableFileTest, RoundTripIsBitExact) {
  std::mt19937_64 rng(31337);
  std::normal_distribution<double> n(0.0, 1e3);
  for (int trial = 0; trial < 10; ++trial) {
    const int ns = 1 + trial * 7, na = 1 + trial % 4;
    Eigen::MatrixXd m(ns, na);
    for (int i = 0; i < m.size(); ++i) m.data()[i] = n(rng);
    m(0, 0) = -0.0;
    const QTableRecord rec{QTable(m), trial * 3, trial * 100};
    save_q_table(path("q.bin"), rec);
    const QTableRecord dut = load_q_table(path("q.bin"));
    ASSERT_EQ(dut.table.num_states(), ns);
    ASSERT_EQ(dut.table.num_actions(), na);
    for (int s = 0; s < ns; ++s) {
      for (int a = 0; a < na; ++a) {
        EXPECT_EQ(std::memcmp(&dut.table.values()(s, a), &m(s, a), sizeof(double)), 0);
      }
    }
    EXPECT_EQ(dut.episodes, trial * 3);
    EXPECT_EQ(dut.updates, trial * 100);
  }
  // No temporary left behind.
  int files = 0;
  for (const auto& e : fs::directory_iterator(dir_)) {
    (void)e;
    ++files;
  }
  EXPECT_EQ(files, 1);
}

TEST_F(QTableFileTest, LearnerRoundTripRestoresProgress) {
  QLearningParams p;
  p.epsilon_decay = 0.5;
  QLearning a(3, 2, p, 5);
  a.update(0, 1, 2.0, 1);
  a.update(1, 0, -1.0, 2, true);
  a.end_episode();
  a.end_episode();
  save_q_table(path("learner.bin"), a);
  QLearning dut(3, 2, p, 6);
  load_q_table(path("learner.bin"), &dut);
  EXPECT_EQ(dut.q_table().values(), a.q_table().values());
  EXPECT_EQ(dut.episodes(), 2);
  EXPECT_EQ(dut.num_updates(), 2);
  EXPECT_DOUBLE_EQ(dut.epsilon(), a.epsilon());
  QLearning wrong(4, 2, p, 6);
  EXPECT_THROW(load_q_table(path("learner.bin"), &wrong), ModelError);
}

TEST_F(QTableFileTest, OverwriteReplacesAtomically) {
  save_q_table(path("q.bin"), QTableRecord{QTable(2, 2, 1.0), 0, 0});
  save_q_table(path("q.bin"), QTableRecord{QTable(3, 1, 2.0), 1, 1});
  const QTableRecord dut = load_q_table(path("q.bin"));
  EXPECT_EQ(dut.table.num_states(), 3);
  EXPECT_DOUBLE_EQ(dut.table.value(2, 0), 2.0);
}

TEST_F(QTableFileTest, SaveIntoMissingDirectoryFailsAndNamesThePath) {
  try {
    save_q_table(path("no/such/dir/q.bin"), QTableRecord{});
    FAIL() << "expected ModelError";
  } catch (const ModelError& e) {
    EXPECT_NE(std::string(e.what()).find("no/such/dir"), std::string::npos);
  }
}

TEST_F(QTableFileTest, TruncatedFileIsRejectedAtEveryLength) {
  save_q_table(path("q.bin"), QTableRecord{QTable(4, 3, 0.25), 2, 9});
  const std::vector<char> bytes = read(path("q.bin"));
  for (size_t len = 0; len < bytes.size(); ++len) {
    write(path("cut.bin"), std::vector<char>(bytes.begin(), bytes.begin() + len));
    const std::string msg = error_of(path("cut.bin"));
    EXPECT_FALSE(msg.empty()) << "length " << len;
    if (len >= 8) {
      EXPECT_NE(msg.find("truncated"), std::string::npos) << msg;
    }
  }
  std::vector<char> longer = bytes;
  longer.push_back('x');
  write(path("long.bin"), longer);
  EXPECT_NE(error_of(path("long.bin")).find("trailing"), std::string::npos);
}

TEST_F(QTableFileTest, EveryFlippedBitInTheBodyFailsTheChecksum) {
  save_q_table(path("q.bin"), QTableRecord{QTable(2, 2, 3.0), 1, 1});
  const std::vector<char> bytes = read(path("q.bin"));
  const size_t header = 8 + 4 + 4 + 32;
  for (size_t i = header; i < bytes.size(); ++i) {
    std::vector<char> bad = bytes;
    bad[i] ^= 0x10;
    write(path("bad.bin"), bad);
    EXPECT_NE(error_of(path("bad.bin")).find("checksum"), std::string::npos) << "byte " << i;
  }
}

TEST_F(QTableFileTest, NewerSchemaBadMagicAndMissingFileAreNamed) {
  save_q_table(path("q.bin"), QTableRecord{QTable(2, 2), 0, 0});
  std::vector<char> bytes = read(path("q.bin"));
  std::vector<char> newer = bytes;
  newer[8] = static_cast<char>(kQTableSchemaVersion + 1);
  write(path("newer.bin"), newer);
  EXPECT_NE(error_of(path("newer.bin")).find("newer"), std::string::npos);
  std::vector<char> magic = bytes;
  magic[0] = 'X';
  write(path("magic.bin"), magic);
  EXPECT_NE(error_of(path("magic.bin")).find("not a Q-table"), std::string::npos);
  EXPECT_NE(error_of(path("absent.bin")).find("cannot open"), std::string::npos);
}

}  // namespace
}  // namespace hrc::learning
