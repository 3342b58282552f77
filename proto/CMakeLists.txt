# proto/: swimcap.proto, TCP framing, signed UDP datagrams (issue 2).
# Generated code lands in <build>/proto/swimcap.pb.{h,cc} and is included as
# "proto/swimcap.pb.h" (the build dir is on every swimcap library's include path; the
# .pb.cc finds its "swimcap.pb.h" beside itself).

protobuf_generate(
  LANGUAGE cpp
  PROTOS ${CMAKE_CURRENT_SOURCE_DIR}/swimcap.proto
  PROTOC_OUT_DIR ${CMAKE_CURRENT_BINARY_DIR}
  OUT_VAR swimcap_proto_generated)

# protoc output is not ours to fix: compile it without our warning flags.
set_source_files_properties(${swimcap_proto_generated} PROPERTIES
  GENERATED TRUE COMPILE_OPTIONS "-w")

swimcap_add_library(proto
  SOURCES ${swimcap_proto_generated} messages.cpp framing.cpp datagram.cpp hello_auth.cpp
  PUBLIC_LIBS swimcap::common protobuf::libprotobuf
  PRIVATE_LIBS OpenSSL::Crypto)

# The framed channel over Boost.Asio, separate so the fuzz targets do not link Asio.
swimcap_add_library(proto_asio
  SOURCES asio_channel.cpp
  PUBLIC_LIBS swimcap::proto Boost::headers Threads::Threads)

# Valid sample messages and the fuzz key, shared by the tests and the fuzz targets.
if(SWIMCAP_BUILD_TESTS OR SWIMCAP_FUZZ)
  swimcap_add_library(proto_testing SOURCES testing/samples.cpp PUBLIC_LIBS swimcap::proto)
endif()

# Tests and fuzz targets are registered as their sources land (configure never breaks).
foreach(name messages framing datagram fuzz_seeds hello_auth)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${name}_test.cpp)
    set(labels parser)
    if(name STREQUAL "framing" OR name STREQUAL "datagram")
      list(APPEND labels threads)
    endif()
    swimcap_add_test(proto/${name} SOURCES ${name}_test.cpp LIBS swimcap::proto_testing LABELS ${labels})
  endif()
endforeach()
swimcap_add_test(proto/asio_channel SOURCES asio_channel_test.cpp
  LIBS swimcap::proto_asio swimcap::proto_testing LABELS parser threads)
# GCC 12 reports a false -Wnull-dereference inside Boost.Asio's scheduler once inlined.
# Under TSan GCC 12 also warns (-Wtsan) that Asio's std::atomic_thread_fence is not
# instrumented; the strand's mutexes carry the synchronization TSan checks.
set(asio_warning_opts -Wno-null-dereference)
if(SWIMCAP_SANITIZE MATCHES "thread" AND CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  list(APPEND asio_warning_opts -Wno-tsan)
endif()
set_source_files_properties(asio_channel.cpp asio_channel_test.cpp PROPERTIES
  COMPILE_OPTIONS "${asio_warning_opts}")
foreach(name frame_decoder datagram envelope)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/${name}_fuzzer.cpp)
    swimcap_add_fuzzer(${name} SOURCES fuzz/${name}_fuzzer.cpp LIBS swimcap::proto_testing)
  endif()
endforeach()
