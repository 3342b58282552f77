# common/preflight (h11-deploy): machine checks behind `swimcap-client --check` and
# `swimcap-server --check`, plus sd_notify helpers for the systemd units. Few dependencies
# on purpose: pure checks over measured inputs, thin readers of /proc, statvfs, adjtimex.
swimcap_add_library(preflight
  SOURCES preflight.cpp notify.cpp
  PUBLIC_LIBS swimcap::common
  PRIVATE_LIBS fmt::fmt PkgConfig::LIBSYSTEMD)
swimcap_add_test(common/preflight SOURCES preflight_test.cpp LIBS swimcap::preflight)
swimcap_add_test(common/notify SOURCES notify_test.cpp LIBS swimcap::preflight LABELS threads)
