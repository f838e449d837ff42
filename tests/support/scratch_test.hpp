#pragma once
/// \file scratch_test.hpp
/// A GoogleTest fixture with a fresh scratch folder per test,
/// <tmp>/drumcal_<prefix>_<test name>_<pid>, removed when the test ends.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <string>
#include <utility>

namespace test_support {

class ScratchTest : public ::testing::Test {
 protected:
  explicit ScratchTest(std::string prefix) : prefix_(std::move(prefix)) {}
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = std::filesystem::temp_directory_path() /
           ("drumcal_" + prefix_ + "_" + std::string(info->name()) + "_" + std::to_string(::getpid()));
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  std::filesystem::path dir_;  ///< this test's scratch folder

 private:
  std::string prefix_;
};

}  // namespace test_support
