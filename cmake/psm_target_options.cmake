# Per-target settings shared by every psm target (no global flags).

# Warnings for a target of ours.
function(psm_warnings target)
  target_compile_options(${target} PRIVATE
      $<$<CXX_COMPILER_ID:GNU,Clang>:-Wall -Wextra -Wshadow -Wconversion -Wno-sign-conversion>
      $<$<AND:$<CXX_COMPILER_ID:GNU,Clang>,$<BOOL:${PSM_WERROR}>>:-Werror>)
endfunction()

# Sanitizers (PSM_SANITIZE) for a target of ours, compile and link.
function(psm_sanitize target)
  if(PSM_SANITIZE)
    target_compile_options(${target} PRIVATE -fsanitize=${PSM_SANITIZE} -fno-omit-frame-pointer -g)
    target_link_options(${target} PRIVATE -fsanitize=${PSM_SANITIZE})
  endif()
endfunction()

# Everything a psm target gets.
function(psm_target target)
  target_compile_features(${target} PUBLIC cxx_std_20)
  psm_warnings(${target})
  psm_sanitize(${target})
endfunction()
