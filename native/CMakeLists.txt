cmake_minimum_required(VERSION 3.18)
project(kdcast LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

find_package(Python COMPONENTS Interpreter Development.Module REQUIRED)
find_package(pybind11 CONFIG REQUIRED)
find_package(Threads REQUIRED)

# The watertight test relies on an edge being evaluated with identical rounding from both of its
# triangles; fused multiply-adds (contracted by default where the target has FMA) would break that.
if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  add_compile_options(-ffp-contract=off)
endif()
# The packet kernels pass 32- and 64-byte vectors only inside functions compiled for AVX2 /
# AVX-512 (packet_traversal.cpp), where GCC's note about their ABI elsewhere does not apply.
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  add_compile_options(-Wno-psabi)
endif()

option(KDCAST_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
if(KDCAST_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

# The C++ core (no Python), linked into the module; usable from C++ tests and fuzzers too.
file(GLOB KDCAST_CORE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/core/*.cpp)
add_library(kdcast_core STATIC ${KDCAST_CORE_SOURCES})
target_include_directories(kdcast_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(kdcast_core PUBLIC Threads::Threads)
set_target_properties(kdcast_core PROPERTIES POSITION_INDEPENDENT_CODE ON)

# kdcast.sweep_steps() reports source paths relative to the repository root.
get_filename_component(KDCAST_REPO_ROOT ${CMAKE_CURRENT_SOURCE_DIR} DIRECTORY)
foreach(src ${KDCAST_CORE_SOURCES})
  file(RELATIVE_PATH rel ${KDCAST_REPO_ROOT} ${src})
  set_source_files_properties(${src} PROPERTIES COMPILE_DEFINITIONS "KDCAST_SOURCE_PATH=\"${rel}\"")
endforeach()

if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  target_compile_options(kdcast_core PRIVATE -Wall -Wextra)
endif()

file(GLOB KDCAST_BINDING_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/bindings/*.cpp)
pybind11_add_module(_kdcast ${KDCAST_BINDING_SOURCES})
target_link_libraries(_kdcast PRIVATE kdcast_core)
install(TARGETS _kdcast DESTINATION kdcast)
