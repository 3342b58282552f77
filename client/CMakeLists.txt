# client: see docs/ and DESIGN.md. Targets are added by the issues that build this module.

# --- h5-net: networked part of swimcap-client (clock sync, server session) ---
foreach(h5_dir clocksync session)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${h5_dir}/CMakeLists.txt)
    add_subdirectory(${h5_dir})
  endif()
endforeach()
