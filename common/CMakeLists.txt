swimcap_add_library(common
  SOURCES time.cpp result.cpp
  PUBLIC_LIBS fmt::fmt Threads::Threads)

swimcap_add_test(common/time SOURCES time_test.cpp LIBS swimcap::common)
swimcap_add_test(common/result SOURCES result_test.cpp LIBS swimcap::common)
