cmake_minimum_required(VERSION 3.24)
if(DEFINED SKBUILD_PROJECT_NAME)
  project(${SKBUILD_PROJECT_NAME} VERSION ${SKBUILD_PROJECT_VERSION} LANGUAGES CXX)
else()
  project(hrc VERSION 0.1.0 LANGUAGES CXX)
endif()

if(DEFINED SKBUILD)
  set(_hrc_python_default ON)
else()
  set(_hrc_python_default OFF)
endif()
option(HRC_BUILD_PYTHON "Build the Python extension module" ${_hrc_python_default})
option(HRC_BUILD_TESTS "Build the GoogleTest suite" OFF)
option(HRC_WERROR "Treat warnings as errors" OFF)
set(HRC_SANITIZE "" CACHE STRING "Sanitizers, e.g. address,undefined")

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(BUILD_SHARED_LIBS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

find_package(PkgConfig REQUIRED)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
# Bullet in double precision: the float64 libraries must match BT_USE_DOUBLE_PRECISION.
pkg_check_modules(BULLET REQUIRED IMPORTED_TARGET bullet-float64)
pkg_check_modules(LCM REQUIRED IMPORTED_TARGET lcm)
find_program(LCM_GEN lcm-gen REQUIRED)
# Java only for hrc_types.jar, which lets lcm-spy decode our channels (hrc spy); the cell,
# the study and the Python package build without it.
find_package(Java 11 COMPONENTS Development)
find_file(LCM_JAR lcm.jar PATHS /usr/share/java /usr/local/share/java)
if(Java_FOUND AND Java_JAR_EXECUTABLE AND LCM_JAR)
  set(HRC_JAVA_TYPES ON)
else()
  set(HRC_JAVA_TYPES OFF)
  message(STATUS "hrc: no JDK or lcm.jar (Debian default-jdk-headless, liblcm-java): "
                 "hrc_types.jar for lcm-spy is not built")
endif()

add_library(hrc_options INTERFACE)
target_compile_options(hrc_options INTERFACE -Wall -Wextra -Wpedantic
  $<$<BOOL:${HRC_WERROR}>:-Werror>)
if(HRC_SANITIZE)
  target_compile_options(hrc_options INTERFACE -fsanitize=${HRC_SANITIZE}
    -fno-omit-frame-pointer -fno-sanitize-recover=all)
  target_link_options(hrc_options INTERFACE -fsanitize=${HRC_SANITIZE})
endif()

add_subdirectory(lcmtypes)
add_subdirectory(cpp)
if(HRC_BUILD_PYTHON)
  add_subdirectory(bindings)
endif()
if(HRC_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests/cpp)
endif()

# Outside a wheel build, `cmake --install BUILD --prefix STAGE` lays out a complete
# importable package in STAGE/hrc_cpp (for PYTHONPATH=STAGE during development).
if(HRC_BUILD_PYTHON AND NOT DEFINED SKBUILD)
  install(DIRECTORY python/hrc_cpp/ DESTINATION hrc_cpp PATTERN __pycache__ EXCLUDE)
endif()
