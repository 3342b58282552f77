# bench: see docs/ and DESIGN.md. Targets are added by the issues that build this module.
if(TARGET swimcap_sim)
  swimcap_add_executable(bench_sim_render SOURCES bench_sim_render.cpp LIBS swimcap::sim)
endif()
