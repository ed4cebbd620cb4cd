find_package(Python 3.9 REQUIRED COMPONENTS Interpreter Development.Module)
find_package(pybind11 CONFIG REQUIRED)

# One binding file per C++ area (<area>_py.cc), all in the private module hrc_cpp._core.
file(GLOB _bindings CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
python_add_library(_core MODULE ${_bindings} WITH_SOABI)
target_link_libraries(_core PRIVATE pybind11::headers hrc::runs hrc::space)
target_compile_definitions(_core PRIVATE HRC_VERSION="${PROJECT_VERSION}")

install(TARGETS _core DESTINATION hrc_cpp)
install(DIRECTORY ${HRC_LCMTYPES_PYTHON_DIR}/ DESTINATION hrc_cpp/msg)
install(FILES ${HRC_LCMTYPES_JAR} DESTINATION hrc_cpp/java)
