# Message types: lcm-gen emits C++, Python and Java at build time; the Java classes are
# packed into hrc_types.jar so lcm-spy can decode our channels.
set(HRC_LCM_TYPES
  access_event_t cell_state_t feedback_t robot_cmd_t robot_state_t
  selection_decision_t sim_clock_t skeleton_t task_estimate_t)

set(_gen ${CMAKE_CURRENT_BINARY_DIR})
set(_lcm_files "")
set(_outputs "")
foreach(t IN LISTS HRC_LCM_TYPES)
  list(APPEND _lcm_files ${CMAKE_CURRENT_SOURCE_DIR}/hrc/${t}.lcm)
  list(APPEND _outputs ${_gen}/cpp/hrc/${t}.hpp ${_gen}/python/hrc/${t}.py
                       ${_gen}/java/hrc/${t}.java)
endforeach()

add_custom_command(
  OUTPUT ${_outputs} ${_gen}/python/hrc/__init__.py
  COMMAND ${CMAKE_COMMAND} -E rm -rf ${_gen}/cpp ${_gen}/python ${_gen}/java
  COMMAND ${LCM_GEN} --cpp --cpp-hpath ${_gen}/cpp --python --ppath ${_gen}/python
          --java --jpath ${_gen}/java ${_lcm_files}
  DEPENDS ${_lcm_files}
  COMMENT "lcm-gen: C++, Python and Java message types")

if(HRC_JAVA_TYPES)
  set(_java_sources ${_outputs})
  list(FILTER _java_sources INCLUDE REGEX "\\.java$")
  add_custom_command(
    OUTPUT ${_gen}/hrc_types.jar
    COMMAND ${CMAKE_COMMAND} -E make_directory ${_gen}/classes
    COMMAND ${Java_JAVAC_EXECUTABLE} -nowarn -source 8 -target 8 -cp ${LCM_JAR}
            -d ${_gen}/classes ${_java_sources}
    COMMAND ${Java_JAR_EXECUTABLE} cf ${_gen}/hrc_types.jar -C ${_gen}/classes .
    DEPENDS ${_outputs}
    COMMENT "javac + jar: hrc_types.jar for lcm-spy")
  add_custom_target(hrc_lcmtypes_gen ALL DEPENDS ${_outputs} ${_gen}/hrc_types.jar)
  set(HRC_LCMTYPES_JAR ${_gen}/hrc_types.jar PARENT_SCOPE)
else()
  add_custom_target(hrc_lcmtypes_gen ALL DEPENDS ${_outputs})
  set(HRC_LCMTYPES_JAR "" PARENT_SCOPE)
endif()
add_library(hrc_lcmtypes INTERFACE)
add_library(hrc::lcmtypes ALIAS hrc_lcmtypes)
add_dependencies(hrc_lcmtypes hrc_lcmtypes_gen)
target_include_directories(hrc_lcmtypes INTERFACE ${_gen}/cpp)
target_link_libraries(hrc_lcmtypes INTERFACE PkgConfig::LCM)

set(HRC_LCMTYPES_PYTHON_DIR ${_gen}/python/hrc PARENT_SCOPE)
