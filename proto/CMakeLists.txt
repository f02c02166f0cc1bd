# The protocol: C++ messages and gRPC stubs for tessera.v1, one library for the coordinator,
# the worker and the client.
set(_proto_names tessera/v1/common tessera/v1/client tessera/v1/worker grpc/health/v1/health)
set(_gen_dir ${CMAKE_CURRENT_BINARY_DIR}/gen)
file(MAKE_DIRECTORY ${_gen_dir})
get_target_property(_grpc_plugin gRPC::grpc_cpp_plugin LOCATION)
set(_srcs "")
foreach(_n IN LISTS _proto_names)
  set(_proto ${CMAKE_CURRENT_SOURCE_DIR}/${_n}.proto)
  set(_base ${_gen_dir}/${_n})
  add_custom_command(
    OUTPUT ${_base}.pb.cc ${_base}.pb.h ${_base}.grpc.pb.cc ${_base}.grpc.pb.h
    COMMAND protobuf::protoc
      --proto_path=${CMAKE_CURRENT_SOURCE_DIR}
      --cpp_out=${_gen_dir}
      --grpc_out=${_gen_dir}
      --plugin=protoc-gen-grpc=${_grpc_plugin}
      ${_proto}
    DEPENDS ${_proto} protobuf::protoc gRPC::grpc_cpp_plugin
    COMMENT "protoc ${_n}.proto"
    VERBATIM)
  list(APPEND _srcs ${_base}.pb.cc ${_base}.grpc.pb.cc)
endforeach()

add_library(tessera_proto STATIC ${_srcs})
# Generated files define the same file-static tables (schemas, file_default_instances):
# they cannot share a unity translation unit.
set_target_properties(tessera_proto PROPERTIES UNITY_BUILD OFF)
target_include_directories(tessera_proto SYSTEM PUBLIC ${_gen_dir})
target_link_libraries(tessera_proto PUBLIC protobuf::libprotobuf gRPC::grpc++)
# Generated code is not ours to warn about.
target_compile_options(tessera_proto PRIVATE -w)
