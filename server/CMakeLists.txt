# server/: swimcap-server daemon and swimcapctl (issue 5). Pure session bookkeeping
# (take state machine, node registry) is its own small library so it is tested alone.
swimcap_add_library(server_session
  SOURCES take_state.cpp node_registry.cpp
  PUBLIC_LIBS swimcap::common)
swimcap_add_test(server/take_state SOURCES take_state_test.cpp LIBS swimcap::server_session)
swimcap_add_test(server/node_registry SOURCES node_registry_test.cpp LIBS swimcap::server_session)

swimcap_add_library(server_clock
  SOURCES clock_responder.cpp
  PUBLIC_LIBS swimcap::clocksync swimcap::proto)
swimcap_add_test(server/clock_sync_loopback SOURCES clock_sync_loopback_test.cpp
  LIBS swimcap::server_clock swimcap::clocksync LABELS threads)
