#pragma once
/// \file mpi_scratch.hpp
/// What the MPI tests share: the mpirun prefix that runs as root and oversubscribes the two
/// cores, and a per-process scratch folder removed when the test process exits.
#include <unistd.h>

#include <filesystem>
#include <string>
#include <system_error>

namespace test_support {

inline const std::string kMpirun =
    "OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 OMPI_MCA_rmaps_base_oversubscribe=1 "
    "mpirun --oversubscribe --allow-run-as-root -np ";

/// <tmp>/drumcal_<prefix>_<pid>/, removed with the object.
class ScratchRoot {
 public:
  explicit ScratchRoot(const std::string& prefix)
      : root_(std::filesystem::temp_directory_path() / ("drumcal_" + prefix + "_" + std::to_string(::getpid()))) {}
  ~ScratchRoot() {
    std::error_code ec;
    std::filesystem::remove_all(root_, ec);
  }
  /// A fresh empty folder `name` below the root.
  std::filesystem::path make(const std::string& name) const {
    const std::filesystem::path p = root_ / name;
    std::filesystem::remove_all(p);
    std::filesystem::create_directories(p);
    return p;
  }

 private:
  std::filesystem::path root_;
};

}  // namespace test_support
