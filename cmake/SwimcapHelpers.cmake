# Helpers that keep every module's CMakeLists.txt short and uniform.
#
#   swimcap_add_library(<module> SOURCES ... [PUBLIC_LIBS ...] [PRIVATE_LIBS ...])
#       -> target swimcap_<module>, alias swimcap::<module>; include root is the repo root,
#          so headers are included as "common/time.h".
#   swimcap_add_test(<module>/<name> SOURCES ... [LIBS ...] [LABELS parser threads ...])
#       -> a GoogleTest executable registered in CTest as "<module>/<name>".
#          Tests labelled "parser" or "threads" are rebuilt and rerun under the
#          sanitizer presets by `make check` (target `sanitized_tests`).
#   swimcap_add_fuzzer(<name> SOURCES ... [LIBS ...])
#       -> a libFuzzer target when SWIMCAP_FUZZ is on (clang only).
#   swimcap_add_executable(<name> SOURCES ... [LIBS ...])

set(SWIMCAP_WARNINGS -Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor -Wcast-align
    -Woverloaded-virtual -Wformat=2 -Wimplicit-fallthrough)
if(SWIMCAP_WERROR)
  list(APPEND SWIMCAP_WARNINGS -Werror)
endif()

if(SWIMCAP_SANITIZE)
  add_compile_options(-fsanitize=${SWIMCAP_SANITIZE} -fno-omit-frame-pointer -fno-sanitize-recover=all)
  add_link_options(-fsanitize=${SWIMCAP_SANITIZE})
endif()

function(swimcap_target_defaults target)
  target_compile_options(${target} PRIVATE ${SWIMCAP_WARNINGS})
  target_compile_features(${target} PUBLIC cxx_std_20)
endfunction()

function(swimcap_add_library module)
  cmake_parse_arguments(ARG "" "" "SOURCES;PUBLIC_LIBS;PRIVATE_LIBS" ${ARGN})
  add_library(swimcap_${module} ${ARG_SOURCES})
  add_library(swimcap::${module} ALIAS swimcap_${module})
  target_include_directories(swimcap_${module} PUBLIC
      $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}> $<BUILD_INTERFACE:${PROJECT_BINARY_DIR}>)
  target_link_libraries(swimcap_${module} PUBLIC ${ARG_PUBLIC_LIBS} PRIVATE ${ARG_PRIVATE_LIBS})
  swimcap_target_defaults(swimcap_${module})
endfunction()

function(swimcap_add_executable name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS})
  swimcap_target_defaults(${name})
endfunction()

function(swimcap_add_test test_name)
  if(NOT SWIMCAP_BUILD_TESTS)
    return()
  endif()
  cmake_parse_arguments(ARG "" "TIMEOUT" "SOURCES;LIBS;LABELS" ${ARGN})
  string(REPLACE "/" "_" exe "test_${test_name}")
  add_executable(${exe} ${ARG_SOURCES})
  target_link_libraries(${exe} PRIVATE ${ARG_LIBS} GTest::gtest GTest::gmock GTest::gtest_main)
  swimcap_target_defaults(${exe})
  add_test(NAME ${test_name} COMMAND ${exe})
  if(NOT ARG_TIMEOUT)
    set(ARG_TIMEOUT 300)
  endif()
  set_tests_properties(${test_name} PROPERTIES TIMEOUT ${ARG_TIMEOUT}
      ENVIRONMENT "SWIMCAP_SOURCE_DIR=${PROJECT_SOURCE_DIR};SWIMCAP_BINARY_DIR=${PROJECT_BINARY_DIR}")
  string(REPLACE "/" ";" parts "${test_name}")
  list(GET parts 0 module)
  set(labels ${module} ${ARG_LABELS})
  set_tests_properties(${test_name} PROPERTIES LABELS "${labels}")
  if("parser" IN_LIST ARG_LABELS OR "threads" IN_LIST ARG_LABELS)
    set_property(GLOBAL APPEND PROPERTY SWIMCAP_SANITIZED_TESTS ${exe})
  endif()
endfunction()

# A test that is a script (shell/python) rather than a GoogleTest binary, e.g. in tests/.
function(swimcap_add_script_test test_name)
  if(NOT SWIMCAP_BUILD_TESTS)
    return()
  endif()
  cmake_parse_arguments(ARG "" "TIMEOUT" "COMMAND;DEPENDS;LABELS" ${ARGN})
  add_test(NAME ${test_name} COMMAND ${ARG_COMMAND} WORKING_DIRECTORY ${PROJECT_BINARY_DIR})
  if(NOT ARG_TIMEOUT)
    set(ARG_TIMEOUT 600)
  endif()
  string(REPLACE "/" ";" parts "${test_name}")
  list(GET parts 0 module)
  set_tests_properties(${test_name} PROPERTIES TIMEOUT ${ARG_TIMEOUT} LABELS "${module};${ARG_LABELS}"
      ENVIRONMENT "SWIMCAP_SOURCE_DIR=${PROJECT_SOURCE_DIR};SWIMCAP_BINARY_DIR=${PROJECT_BINARY_DIR}")
endfunction()

function(swimcap_add_fuzzer name)
  if(NOT SWIMCAP_FUZZ)
    return()
  endif()
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(fuzz_${name} ${ARG_SOURCES})
  target_link_libraries(fuzz_${name} PRIVATE ${ARG_LIBS})
  target_compile_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
  target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
  swimcap_target_defaults(fuzz_${name})
  set_property(GLOBAL APPEND PROPERTY SWIMCAP_FUZZERS fuzz_${name})
endfunction()

function(swimcap_finalize)
  get_property(sanitized GLOBAL PROPERTY SWIMCAP_SANITIZED_TESTS)
  add_custom_target(sanitized_tests)
  if(sanitized)
    add_dependencies(sanitized_tests ${sanitized})
  endif()
  get_property(fuzzers GLOBAL PROPERTY SWIMCAP_FUZZERS)
  add_custom_target(fuzzers)
  if(fuzzers)
    add_dependencies(fuzzers ${fuzzers})
    string(REPLACE ";" " " fuzzer_list "${fuzzers}")
    file(WRITE ${PROJECT_BINARY_DIR}/fuzzers.txt "${fuzzer_list}\n")
  endif()
endfunction()

find_program(SWIMCAP_CCACHE ccache)
if(SWIMCAP_CCACHE)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${SWIMCAP_CCACHE})
  set(CMAKE_C_COMPILER_LAUNCHER ${SWIMCAP_CCACHE})
endif()
