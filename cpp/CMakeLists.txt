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

# scripts/check_includes.py (run by scripts/test.sh) fails when an include crosses an edge
# not written here, or an edge here is never used.
hrc_area(common     DEPS Eigen3::Eigen)
hrc_area(skt        DEPS hrc::common)
hrc_area(estimation DEPS hrc::common)
hrc_area(learning   DEPS hrc::common)
hrc_area(selection  DEPS hrc::common hrc::learning)
hrc_area(robot      DEPS hrc::common PkgConfig::BULLET)
hrc_area(sim        DEPS hrc::common)
# planning/: the robot's own planning (lattices, the detour around an obstacle), which the
# production cell uses; space/: the experiments of paper 001, which it never does.
hrc_area(planning   DEPS hrc::learning hrc::robot)
hrc_area(space      DEPS hrc::planning hrc::learning hrc::robot)
hrc_area(bus        DEPS hrc::common hrc::lcmtypes)
find_package(nlohmann_json 3 REQUIRED)  # Debian nlohmann-json3-dev: cell_model.json
hrc_area(model      DEPS hrc::common hrc::skt nlohmann_json::nlohmann_json)
hrc_area(cell       DEPS hrc::bus hrc::model hrc::skt hrc::estimation hrc::selection hrc::robot
                         hrc::planning)
hrc_area(world      DEPS hrc::bus hrc::cell hrc::sim)
hrc_area(runs       DEPS hrc::bus hrc::model hrc::cell hrc::world hrc::selection hrc::sim
                         nlohmann_json::nlohmann_json)

add_executable(hrc_runtime_app apps/hrc_runtime.cc)
set_target_properties(hrc_runtime_app PROPERTIES OUTPUT_NAME hrc_runtime)
target_link_libraries(hrc_runtime_app PRIVATE hrc::runs)
target_compile_definitions(hrc_runtime_app PRIVATE HRC_VERSION="${PROJECT_VERSION}")
install(TARGETS hrc_runtime_app DESTINATION hrc_cpp/bin)
