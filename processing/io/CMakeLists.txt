swimcap_add_library(process_io
  SOURCES input_error.cpp csv.cpp progress.cpp
  PUBLIC_LIBS fmt::fmt)
