# tests: see docs/ and DESIGN.md. Targets are added by the issues that build this module.

# --- h5-net: networked session tests (tests/net/) ---
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/net/CMakeLists.txt)
  add_subdirectory(net)
endif()

# --- h11-deploy: units, install layout, .deb, preflight against broken setups (tests/deploy/) ---
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/deploy/CMakeLists.txt)
  add_subdirectory(deploy)
endif()

# --- h-chaos: fault matrix and hostile peers (tests/chaos/), soak (tests/soak/) ---
foreach(chaos_dir chaos soak)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${chaos_dir}/CMakeLists.txt)
    add_subdirectory(${chaos_dir})
  endif()
endforeach()

# --- h-run: the whole pipeline end to end against the sim's ground truth (tests/e2e/) ---
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/e2e/CMakeLists.txt)
  add_subdirectory(e2e)
endif()
