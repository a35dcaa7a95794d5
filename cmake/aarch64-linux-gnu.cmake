# Cross-compiling for arm64 Linux with Debian's cross toolchain (g++-aarch64-linux-gnu) against
# the arm64 packages of the same machine (dpkg --add-architecture arm64): their libraries are in
# /usr/lib/aarch64-linux-gnu, their headers in /usr/include beside the host's (multiarch), so the
# host's root is the target's and only the library architecture changes. Binaries run under
# qemu-user (CMAKE_CROSSCOMPILING_EMULATOR: ctest needs no binfmt registration).
# scripts/cross-check.sh uses this file.
set(CMAKE_SYSTEM_NAME Linux)
set(CMAKE_SYSTEM_PROCESSOR aarch64)
set(CMAKE_LIBRARY_ARCHITECTURE aarch64-linux-gnu)

set(CMAKE_C_COMPILER aarch64-linux-gnu-gcc)
set(CMAKE_CXX_COMPILER aarch64-linux-gnu-g++)

# Find the target's libraries and CMake packages only; programs (the host's tools) anywhere.
# Header-only packages whose CMake files are architecture-independent (Eigen, nlohmann-json,
# CLI11, Catch2 under /usr/share or /usr/lib/cmake) are found as well.
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE BOTH)
set(CMAKE_FIND_ROOT_PATH_MODE_PACKAGE BOTH)
# Never a host (x86-64) library by mistake: the arm64 ones are in their multiarch folder.
set(CMAKE_IGNORE_PATH /usr/lib/x86_64-linux-gnu /lib/x86_64-linux-gnu
                      /usr/lib/x86_64-linux-gnu/cmake)

set(CMAKE_CROSSCOMPILING_EMULATOR qemu-aarch64;-L;/usr/aarch64-linux-gnu)
