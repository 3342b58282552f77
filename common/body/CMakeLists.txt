# Body model: kinematic tree, parametric humanoid, motions with ground truth, meshes (PLY)
# and the joints file. Needs only Eigen (+ swimcap::common) so the fuzz preset builds it.
swimcap_add_library(body
  SOURCES rotation.cpp kinematic_tree.cpp primitives.cpp body_model.cpp humanoid.cpp motion.cpp
          mesh.cpp ply.cpp surface.cpp joints_file.cpp
  PUBLIC_LIBS swimcap::common Eigen3::Eigen
  PRIVATE_LIBS nlohmann_json::nlohmann_json)

swimcap_add_test(common/body_rotation SOURCES rotation_test.cpp LIBS swimcap::body)
swimcap_add_test(common/body_kinematic_tree SOURCES kinematic_tree_test.cpp LIBS swimcap::body)
swimcap_add_test(common/body_primitives SOURCES primitives_test.cpp LIBS swimcap::body)
swimcap_add_test(common/body_humanoid SOURCES humanoid_test.cpp LIBS swimcap::body)
swimcap_add_test(common/body_motion SOURCES motion_test.cpp LIBS swimcap::body)
swimcap_add_test(common/body_mesh SOURCES mesh_test.cpp LIBS swimcap::body)
swimcap_add_test(common/body_surface SOURCES surface_test.cpp LIBS swimcap::body)
swimcap_add_test(common/body_ply SOURCES ply_test.cpp LIBS swimcap::body nlohmann_json::nlohmann_json
  LABELS parser)
swimcap_add_test(common/body_joints_file SOURCES joints_file_test.cpp
  LIBS swimcap::body nlohmann_json::nlohmann_json LABELS parser)

swimcap_add_fuzzer(ply SOURCES ply_fuzzer.cpp LIBS swimcap::body)
swimcap_add_fuzzer(joints SOURCES joints_fuzzer.cpp LIBS swimcap::body)

if(NOT SWIMCAP_FUZZ_ONLY)
  swimcap_add_executable(swimcap-body-export SOURCES body_export_main.cpp LIBS swimcap::body CLI11::CLI11)
  # GCC 12 reports a false -Wnull-dereference in CLI11's inlined std::string code (as in
  # client/ and processing/).
  set_source_files_properties(body_export_main.cpp PROPERTIES COMPILE_OPTIONS -Wno-null-dereference)
  swimcap_add_script_test(common/body_export
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/body_export_test.sh TIMEOUT 120)
endif()
