# tests/chaos/: the fault matrix (chaos.py), hostile peers on the LAN (security.py) and the
# frame accounting they share (reconcile.py, tested alone by reconcile_test.py).
# Cross-process, in network namespaces; 77 = skipped (not root), never a silent pass.
# `make chaos` runs chaos.py --mode long; the short mode below is part of `make check`.
if(NOT SWIMCAP_BUILD_TESTS)
  return()
endif()
swimcap_add_script_test(chaos/reconcile
  COMMAND python3 ${CMAKE_CURRENT_SOURCE_DIR}/reconcile_test.py
  LABELS chaos TIMEOUT 120)
swimcap_add_script_test(chaos/short
  COMMAND python3 ${CMAKE_CURRENT_SOURCE_DIR}/chaos.py --mode short --build ${PROJECT_BINARY_DIR}
          --json ${PROJECT_BINARY_DIR}/chaos-short.json --markdown ${PROJECT_BINARY_DIR}/chaos-short.md
  LABELS chaos net TIMEOUT 600)
swimcap_add_script_test(chaos/security
  COMMAND python3 ${CMAKE_CURRENT_SOURCE_DIR}/security.py --build ${PROJECT_BINARY_DIR}
  LABELS chaos net TIMEOUT 300)
set_tests_properties(chaos/short chaos/security chaos/reconcile PROPERTIES SKIP_RETURN_CODE 77)
# One live session of ours at a time (each renders 3-6 sim cameras on the shared 2 cores).
set_tests_properties(chaos/short chaos/security PROPERTIES RESOURCE_LOCK "swimcap_chaos_session;fake_gige")
