swimcap_add_library(process_io
  SOURCES input_error.cpp csv.cpp progress.cpp
  PUBLIC_LIBS fmt::fmt)

swimcap_add_test(processing/io_csv SOURCES csv_test.cpp LIBS swimcap::process_io LABELS parser)
swimcap_add_test(processing/io_progress SOURCES progress_test.cpp LIBS swimcap::process_io)
