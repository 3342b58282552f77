# tests/soak/: the 3-node soak (soak.py). In CTest (and so in `make check`) the short soak
# runs by default: 6 takes of 6 s, about 75 s, judged on exact frame accounting, daemons
# alive, no fd/thread leak and the server's RSS bound (soak.py docstring); it needs root
# for namespaces and prints SKIP (77) without. `make soak` runs the long one (SOAK_MINUTES,
# 30) with the trend verdict. soak/verdict checks the verdict rules on synthetic series.
if(NOT SWIMCAP_BUILD_TESTS)
  return()
endif()
swimcap_add_script_test(soak/short
  COMMAND python3 ${CMAKE_CURRENT_SOURCE_DIR}/soak.py --short --build ${PROJECT_BINARY_DIR}
          --csv ${PROJECT_BINARY_DIR}/soak-short.csv --json ${PROJECT_BINARY_DIR}/soak-short.json
  LABELS soak net TIMEOUT 300)
set_tests_properties(soak/short PROPERTIES SKIP_RETURN_CODE 77 RESOURCE_LOCK swimcap_chaos_session)
swimcap_add_script_test(soak/verdict
  COMMAND python3 ${CMAKE_CURRENT_SOURCE_DIR}/soak.py --self-test
  LABELS soak TIMEOUT 60)
