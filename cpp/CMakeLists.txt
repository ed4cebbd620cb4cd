# One static library per area, namespace hrc::<area>. The dependency graph between the
# areas is written here, once, and points one way.
function(hrc_area name)
  cmake_parse_arguments(A "" "" "DEPS" ${ARGN})
  file(GLOB _src CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${name}/*.cc)
  if(_src)
    add_library(hrc_${name} STATIC ${_src})
    target_include_directories(hrc_${name} PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
    target_link_libraries(hrc_${name} PUBLIC hrc_options ${A_DEPS})
  else()  # header-only so far
    add_library(hrc_${name} INTERFACE)
    target_include_directories(hrc_${name} INTERFACE ${CMAKE_CURRENT_SOURCE_DIR})
    target_link_libraries(hrc_${name} INTERFACE hrc_options ${A_DEPS})
  endif()
  add_library(hrc::${name} ALIAS hrc_${name})
endfunction()

hrc_area(skt        DEPS Eigen3::Eigen)
hrc_area(estimation DEPS Eigen3::Eigen)
hrc_area(learning   DEPS Eigen3::Eigen)
hrc_area(selection  DEPS hrc::estimation hrc::learning)
hrc_area(robot      DEPS Eigen3::Eigen PkgConfig::BULLET)
hrc_area(sim        DEPS hrc::skt hrc::learning hrc::robot)
hrc_area(space      DEPS hrc::learning hrc::robot)
find_package(nlohmann_json 3 REQUIRED)  # Debian nlohmann-json3-dev: cell_model.json
hrc_area(runtime    DEPS hrc::skt hrc::estimation hrc::selection hrc::robot hrc::sim
                         hrc::lcmtypes nlohmann_json::nlohmann_json)

add_executable(hrc_runtime_app apps/hrc_runtime.cc)
set_target_properties(hrc_runtime_app PROPERTIES OUTPUT_NAME hrc_runtime)
target_link_libraries(hrc_runtime_app PRIVATE hrc::runtime)
target_compile_definitions(hrc_runtime_app PRIVATE HRC_VERSION="${PROJECT_VERSION}")
install(TARGETS hrc_runtime_app DESTINATION hrc_cpp/bin)
