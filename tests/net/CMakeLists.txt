# tests/net/: cross-process session tests (server + nodes in network namespaces).
swimcap_add_executable(swimcap-trigger-probe SOURCES trigger_probe.cpp
  LIBS swimcap::clocksync swimcap::proto)
# Server discovery against the real clock-sync responder (loopback).
swimcap_add_test(net/discovery SOURCES discovery_test.cpp
  LIBS swimcap::client_session swimcap::server_clock LABELS threads parser)
if(SWIMCAP_BUILD_TESTS)
  swimcap_add_script_test(net/session
    COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/session_test.sh --mode ci --build ${PROJECT_BINARY_DIR}
    LABELS net TIMEOUT 240)
  # 77 = skipped (not root: network namespaces need it), never a silent pass.
  set_tests_properties(net/session PROPERTIES SKIP_RETURN_CODE 77)
  # sd_notify READY/WATCHDOG/STATUS/STOPPING of both daemons, server SIGHUP reload and
  # --check, against a notify socket the test owns (loopback, no root needed).
  swimcap_add_script_test(net/notify
    COMMAND python3 ${CMAKE_CURRENT_SOURCE_DIR}/notify_test.py --build ${PROJECT_BINARY_DIR}
    LABELS net TIMEOUT 120)
endif()
