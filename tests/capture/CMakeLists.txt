# Cross-process recording tests: swimcap-client as a separate process, ffprobe as the
# independent reader, kill -9 mid-take, the fake GigE camera when aravis is built.
# Added from client/CMakeLists.txt (after the swimcap-client target exists).
swimcap_add_script_test(capture/record_e2e
  COMMAND python3 ${CMAKE_CURRENT_SOURCE_DIR}/record_e2e.py $<TARGET_FILE:swimcap-client>
  LABELS e2e TIMEOUT 300)
# It starts its own arv-fake-gv-camera on 127.0.0.1; two fake cameras there answer each
# other's GVCP requests and time out, so it shares the lock with the other fake-camera tests.
if(TEST capture/record_e2e)
  set_tests_properties(capture/record_e2e PROPERTIES RESOURCE_LOCK fake_gige)
endif()
