find_package(Python3 REQUIRED COMPONENTS Interpreter)
add_test(NAME rtms_kin_cli COMMAND Python3::Interpreter ${CMAKE_CURRENT_SOURCE_DIR}/rtms_kin_test.py $<TARGET_FILE:rtms-kin>)
