# Pieces shared by the client, the worker and the coordinator. No Embree here: the
# coordinator links only this and the protocol.
add_library(tessera_common STATIC
  src/error.cpp
  src/weighted_tile.cpp
  src/accumulator.cpp
  src/image.cpp
  src/tiling.cpp
  src/convergence.cpp
  src/error_estimator.cpp
  src/digest.cpp
  src/file.cpp
  src/filter_shape.cpp
)
target_include_directories(tessera_common PUBLIC include)
target_link_libraries(tessera_common PUBLIC fmt::fmt OpenEXR::OpenEXR PRIVATE PNG::PNG OpenSSL::Crypto)
target_compile_definitions(tessera_common PUBLIC TESSERA_VERSION="${PROJECT_VERSION}")
