rtms_add_test(mcap_tests
  SOURCES mcap_test.cpp
  LIBS rtms::mcap
  TEST_PREFIX mcap.)

# An independent reader: npm's @mcap/core (the format's own TypeScript library) reads sample
# files from our writer, through the index and linearly. The packages are pinned in
# npm/package-lock.json and installed into the build directory, never the source tree.
add_executable(mcap_write_sample mcap_write_sample.cpp)
target_link_libraries(mcap_write_sample PRIVATE rtms::mcap)
rtms_set_warnings(mcap_write_sample)
set_target_properties(mcap_write_sample PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)

option(RTMS_MCAP_CORE_CHECK "Check recordings with npm's @mcap/core (needs node and npm)" ON)
if(RTMS_MCAP_CORE_CHECK)
  find_program(RTMS_NODE node)
  find_program(RTMS_NPM npm)
  if(NOT RTMS_NODE OR NOT RTMS_NPM)
    message(FATAL_ERROR
      "The MCAP check with @mcap/core needs node and npm (Node.js 18 or later); found "
      "node: '${RTMS_NODE}', npm: '${RTMS_NPM}'. Install Node.js with its npm, or configure "
      "with -DRTMS_MCAP_CORE_CHECK=OFF to build without this check.")
  endif()

  set(npm_dir ${CMAKE_CURRENT_BINARY_DIR}/npm)
  set(npm_stamp ${npm_dir}/npm-ci.stamp)
  # npm runs in npm_dir through `cmake -E chdir`, not WORKING_DIRECTORY: Unix Makefiles cd
  # into the WORKING_DIRECTORY before the first command runs, so in a fresh build directory
  # they failed before make_directory could create it (Ninja makes an output's folder first,
  # which hid it). .ci/run builds this target with Unix Makefiles.
  add_custom_command(OUTPUT ${npm_stamp}
    COMMAND ${CMAKE_COMMAND} -E make_directory ${npm_dir}
    COMMAND ${CMAKE_COMMAND} -E copy_if_different ${CMAKE_CURRENT_SOURCE_DIR}/npm/package.json
            ${CMAKE_CURRENT_SOURCE_DIR}/npm/package-lock.json ${npm_dir}
    COMMAND ${CMAKE_COMMAND} -E chdir ${npm_dir} ${RTMS_NPM} ci --no-audit --no-fund
    COMMAND ${CMAKE_COMMAND} -E touch ${npm_stamp}
    DEPENDS npm/package.json npm/package-lock.json
    COMMENT "npm ci: @mcap/core and its decompressors into ${npm_dir}"
    VERBATIM)
  # The script beside its node_modules, so it runs standalone from there on any recording.
  add_custom_command(OUTPUT ${npm_dir}/check_with_mcap_core.mjs
    COMMAND ${CMAKE_COMMAND} -E copy ${CMAKE_CURRENT_SOURCE_DIR}/check_with_mcap_core.mjs ${npm_dir}
    DEPENDS check_with_mcap_core.mjs ${npm_stamp}
    VERBATIM)
  add_custom_target(mcap_npm ALL DEPENDS ${npm_stamp} ${npm_dir}/check_with_mcap_core.mjs)

  # The sample: 3000 cycles of 1 kHz; /sample/force every 2nd cycle, /sample/status every 100th.
  set(sample_counts "/sample/cycle=3000,/sample/force=1500,/sample/status=30")
  foreach(compression none zstd lz4)
    add_test(NAME mcap_core_reads_${compression}
      COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/mcap_core_check.sh $<TARGET_FILE:mcap_write_sample>
              ${RTMS_NODE} ${npm_dir}/check_with_mcap_core.mjs
              ${CMAKE_CURRENT_BINARY_DIR}/sample_${compression}.mcap ${compression} 3000 4530
              ${sample_counts})
  endforeach()
endif()
