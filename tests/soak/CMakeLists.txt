# tests/soak/: the 3-node soak (soak.py). `make soak` runs it for SOAK_MINUTES (30). In CTest
# (and so in `make check`) the 3-minute version runs only with SWIMCAP_CI_SOAK=1 and prints
# SKIP otherwise (77): the chaos tests already take about 3 of the CI minutes.
if(NOT SWIMCAP_BUILD_TESTS)
  return()
endif()
swimcap_add_script_test(soak/ci
  COMMAND python3 ${CMAKE_CURRENT_SOURCE_DIR}/soak.py --ci-gate --minutes 3 --take 10 --idle 3 --warmup 2
          --build ${PROJECT_BINARY_DIR} --csv ${PROJECT_BINARY_DIR}/soak-ci.csv --json ${PROJECT_BINARY_DIR}/soak-ci.json
  LABELS soak net TIMEOUT 420)
set_tests_properties(soak/ci PROPERTIES SKIP_RETURN_CODE 77 RESOURCE_LOCK swimcap_chaos_session)
