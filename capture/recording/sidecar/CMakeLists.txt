# The take sidecar files (frames.csv, manifest.json): writers and parsers, kept in a small
# library with few dependencies so the fuzz preset (SWIMCAP_FUZZ_ONLY) can build it.
swimcap_add_library(capture_sidecar
  SOURCES frames_csv.cpp manifest.cpp
  PUBLIC_LIBS swimcap::common
  PRIVATE_LIBS nlohmann_json::nlohmann_json)

swimcap_add_test(capture/sidecar SOURCES sidecar_test.cpp LIBS swimcap::capture_sidecar LABELS parser)
swimcap_add_fuzzer(frames_csv SOURCES frames_csv_fuzz.cpp LIBS swimcap::capture_sidecar)
swimcap_add_fuzzer(take_manifest SOURCES manifest_fuzz.cpp LIBS swimcap::capture_sidecar)
