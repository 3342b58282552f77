# client/clocksync/: node-side clock sync (LocalClock, timestamped UDP socket, exchange
# client). The server's responder links the socket part too.
swimcap_add_library(clocksync
  SOURCES local_clock.cpp udp_socket.cpp clock_sync_client.cpp
  PUBLIC_LIBS swimcap::common swimcap::clock swimcap::proto)
swimcap_add_test(client/clock_step SOURCES clock_step_test.cpp
  LIBS swimcap::server_clock swimcap::clocksync LABELS threads)
