# Third-party packages, all from Debian 12 (scripts/install-deps.sh installs them).
find_package(Threads REQUIRED)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(tl-expected REQUIRED)
find_package(fcl REQUIRED)
find_package(Simbody REQUIRED)
find_package(nlohmann_json 3.11 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(spdlog REQUIRED)
# cpp-httplib is a prebuilt shared library known only to pkg-config; its compile definitions
# (OpenSSL, zlib, brotli support) must match the library's, and come with the flags.
find_package(PkgConfig REQUIRED)
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
# libpq (Debian libpq-dev): the PostgreSQL store (db/pg_*.cc only).
pkg_check_modules(PQ REQUIRED IMPORTED_TARGET libpq)
find_package(SQLite3 3.37 REQUIRED)  # STRICT tables
# OpenSSL's libcrypto (libssl-dev): API tokens are random bytes from it, kept as SHA-256 hashes.
find_package(OpenSSL REQUIRED COMPONENTS Crypto)
# COIN-OR Clp (coinor-libclp-dev), the LP solver of the static-equilibrium certificate
# (core/physics/statics.cc); measured against GLPK in bench/lp_solver_bench.cc.
pkg_check_modules(CLP REQUIRED IMPORTED_TARGET clp)

# Qhull (convex hulls): the reentrant C library, wrapped in an imported target.
find_path(QHULL_INCLUDE_DIR libqhull_r/libqhull_r.h REQUIRED)
find_library(QHULL_R_LIB NAMES qhull_r REQUIRED)
add_library(dismantle_qhull INTERFACE)
target_include_directories(dismantle_qhull SYSTEM INTERFACE ${QHULL_INCLUDE_DIR})
target_link_libraries(dismantle_qhull INTERFACE ${QHULL_R_LIB})

# HACD (approximate convex decomposition) from Debian's Bullet extras.
find_path(HACD_INCLUDE_DIR hacdHACD.h PATH_SUFFIXES bullet/HACD REQUIRED)
find_library(HACD_LIB NAMES HACD REQUIRED)
add_library(dismantle_hacd INTERFACE)
target_include_directories(dismantle_hacd SYSTEM INTERFACE ${HACD_INCLUDE_DIR})
target_link_libraries(dismantle_hacd INTERFACE ${HACD_LIB})

if(DISMANTLE_BUILD_TESTS)
  find_package(GTest REQUIRED)
endif()
