# Codecs, key files, the sequence rule and the config: single-threaded, pure logic.
rtms_add_test(net_tests
  SOURCES
    auth_test.cpp
    link_config_test.cpp
    sequence_test.cpp
    text_codec_test.cpp
    wire_test.cpp
  LIBS rtms::net PkgConfig::rtms_sodium)
