# tests/deploy (h11-deploy): systemd units, install layout + .deb, preflight checks.
swimcap_add_script_test(deploy/verify_units
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/verify_units.sh TIMEOUT 60)
set_tests_properties(deploy/verify_units PROPERTIES SKIP_RETURN_CODE 77)
swimcap_add_script_test(deploy/package
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/package.sh TIMEOUT 120)
set_tests_properties(deploy/package PROPERTIES SKIP_RETURN_CODE 77)
swimcap_add_script_test(deploy/preflight_broken
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/preflight_broken.sh TIMEOUT 60)
set_tests_properties(deploy/preflight_broken PROPERTIES SKIP_RETURN_CODE 77)
