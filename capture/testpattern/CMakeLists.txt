# The built-in "testpattern" camera backend (synthetic cameras with injectable faults).
swimcap_add_camera_backend(testpattern
  SOURCES testpattern_camera.cpp
  PRIVATE_LIBS PkgConfig::LIBAV fmt::fmt)
