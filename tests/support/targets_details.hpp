// The details file that a targets file written by `drumcal targets` names in its
// [provenance] table (`details`, beside the TOML; app/cmd_targets.cpp).
#pragma once

#include <gtest/gtest.h>
#include <toml++/toml.h>

#include <filesystem>
#include <string>

namespace test_support {

inline std::filesystem::path details_of(const std::filesystem::path& toml_path) {
  const toml::table t = toml::parse_file(toml_path.string());
  const auto name = t["provenance"]["details"].value<std::string>();
  EXPECT_TRUE(name.has_value()) << toml_path << " names no details file";
  return toml_path.parent_path() / name.value_or("missing");
}

}  // namespace test_support
