# Every third-party dependency comes from Debian's packages (deploy/install-deps.sh).
find_package(Threads REQUIRED)
find_package(PkgConfig REQUIRED)
find_package(fmt REQUIRED)
find_package(spdlog REQUIRED)
find_package(toml11 REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(Protobuf REQUIRED)
find_package(OpenSSL REQUIRED)
find_package(Boost 1.74 REQUIRED)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs calib3d video)
find_package(CLI11 CONFIG REQUIRED)
if(SWIMCAP_BUILD_TESTS)
  find_package(GTest REQUIRED)
endif()
if(SWIMCAP_BUILD_BENCH AND NOT SWIMCAP_FUZZ_ONLY)
  find_package(benchmark REQUIRED)
endif()
# FFmpeg libraries (DV encode/decode, Matroska/FFV1 recording, pixel conversion).
pkg_check_modules(LIBAV REQUIRED IMPORTED_TARGET libavcodec libavformat libavutil libswscale)
find_package(OpenCV 4 REQUIRED COMPONENTS videoio)  # processing/calib: board frames from calibration videos
pkg_check_modules(LIBAVFILTER REQUIRED IMPORTED_TARGET libavfilter)  # processing/deinterlace: yadif/bwdif bob
pkg_check_modules(LIBSYSTEMD REQUIRED IMPORTED_TARGET libsystemd)  # common/preflight: sd_notify READY/STATUS/WATCHDOG
