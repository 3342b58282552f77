# tests/e2e: the whole product on simulated cameras, checked against the ground truth.
if(TARGET swimcap-process AND TARGET swimcap-client)
  swimcap_add_script_test(e2e/pipeline
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/pipeline_e2e.sh $<TARGET_FILE:swimcap-process> ${PROJECT_BINARY_DIR}
    TIMEOUT 600)
endif()
