#pragma once
/// \file sha256.hpp
/// SHA-256 (FIPS 180-4) of a byte string or a file, as 64 lowercase hex digits, for the
/// provenance block of a targets file.
///
/// Written by hand (about 80 lines, checked against the FIPS 180-2 test vectors in
/// tests/unit/test_pept_sha256.cpp) rather than linking OpenSSL's libcrypto: libssl-dev is on
/// this machine, but the solver library's CMake dependencies are Eigen, SUNDIALS, toml++ and
/// nlohmann-json only, and adding a crypto library to every build for one checksum of a few
/// input files is not worth the dependency.
#include <string>

namespace drumcal::pept {

std::string sha256_hex(const std::string& bytes);
/// Throws std::runtime_error if the file cannot be read.
std::string sha256_file(const std::string& path);

}  // namespace drumcal::pept
