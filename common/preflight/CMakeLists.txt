# common/preflight (h11-deploy): machine checks behind `swimcap-preflight` (the units'
# ExecStartPre, = the daemons' --check), plus sd_notify helpers for the systemd units. Few
# dependencies on purpose: pure checks over measured inputs, thin readers of /proc, statvfs,
# adjtimex, /dev.
swimcap_add_library(preflight
  SOURCES preflight.cpp notify.cpp
  PUBLIC_LIBS swimcap::common
  PRIVATE_LIBS fmt::fmt PkgConfig::LIBSYSTEMD)
swimcap_add_test(common/preflight SOURCES preflight_test.cpp LIBS swimcap::preflight)
swimcap_add_test(common/notify SOURCES notify_test.cpp LIBS swimcap::preflight LABELS threads)
if(NOT SWIMCAP_FUZZ_ONLY)
  swimcap_add_library(preflight_command SOURCES check_command.cpp
    PUBLIC_LIBS swimcap::preflight PRIVATE_LIBS CLI11::CLI11 fmt::fmt)
  # GCC 12 reports a false -Wnull-dereference inside CLI11's inlined std::string code.
  set_source_files_properties(check_command.cpp PROPERTIES COMPILE_OPTIONS "-Wno-null-dereference")
  swimcap_add_executable(swimcap-preflight SOURCES preflight_main.cpp LIBS swimcap::preflight_command)
endif()
