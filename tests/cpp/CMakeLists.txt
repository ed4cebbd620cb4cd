find_package(GTest REQUIRED)
include(GoogleTest)

# One test executable per area: tests/cpp/<area>/*_test.cc, labelled with the area.
foreach(area skt estimation learning selection robot sim planning space bus model cell world runs)
  file(GLOB _tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${area}/*_test.cc)
  if(_tests)
    add_executable(${area}_test ${_tests})
    target_link_libraries(${area}_test PRIVATE hrc::${area} GTest::gtest GTest::gtest_main)
    target_include_directories(${area}_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})  # support/
    target_compile_definitions(${area}_test PRIVATE
      HRC_TEST_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/../data")
    gtest_discover_tests(${area}_test DISCOVERY_MODE PRE_TEST PROPERTIES LABELS ${area})
  endif()
endforeach()

# The decoder fuzzer (scripts/fuzz_decoders.sh builds it with HRC_SANITIZE): the guard is
# header-only, so it needs the message types and nothing else.
add_executable(decode_fuzz fuzz/decode_fuzz.cc)
target_include_directories(decode_fuzz PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/../../cpp
                           ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(decode_fuzz PRIVATE hrc_options hrc::lcmtypes)
