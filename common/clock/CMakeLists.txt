swimcap_add_library(clock SOURCES clock_sync.cpp PUBLIC_LIBS swimcap::common)
swimcap_add_test(common/clock_sync SOURCES clock_sync_test.cpp LIBS swimcap::clock)
