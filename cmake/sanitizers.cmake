# Applies RTMS_SANITIZE to every target defined after this file is included.
if(RTMS_SANITIZE)
  if(NOT RTMS_SANITIZE MATCHES "^(address,undefined|undefined,address|address|undefined|thread)$")
    message(FATAL_ERROR "RTMS_SANITIZE='${RTMS_SANITIZE}': expected 'address,undefined' or 'thread'")
  endif()
  add_compile_options(-fsanitize=${RTMS_SANITIZE} -fno-omit-frame-pointer -fno-sanitize-recover=all)
  add_link_options(-fsanitize=${RTMS_SANITIZE})
  add_compile_definitions(RTMS_SANITIZED=1)
endif()
