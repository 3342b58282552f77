# tests/net/: cross-process session tests (server + nodes in network namespaces).
swimcap_add_executable(swimcap-trigger-probe SOURCES trigger_probe.cpp
  LIBS swimcap::clocksync swimcap::proto)
if(SWIMCAP_BUILD_TESTS)
  swimcap_add_script_test(net/session
    COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/session_test.sh --mode ci --build ${PROJECT_BINARY_DIR}
    LABELS net TIMEOUT 240)
  # 77 = skipped (not root: network namespaces need it), never a silent pass.
  set_tests_properties(net/session PROPERTIES SKIP_RETURN_CODE 77)
endif()
