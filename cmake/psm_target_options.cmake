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

# Precompiled headers (PSM_PCH) for targets whose translation units re-parse the same large
# third-party headers: CLI11 alone takes about 9 s to parse at -O2, and every test file parses
# GoogleTest. Only third-party and standard headers go in, so our own headers still have to
# include what they use. The arguments are target_precompile_headers' (PRIVATE <h>..., or
# REUSE_FROM another target with the same flags).
function(psm_precompile target)
  if(PSM_PCH)
    target_precompile_headers(${target} ${ARGN})
  endif()
endfunction()

# Code that only drives the libraries (the psm program's option parsing and reports, the tests
# and their drivers) is compiled at -O1 in the optimised configurations; the libraries keep the
# build type's level. Every vertex loop runs inside psm_engine / psm_io / psm_render, and -O3 on
# CLI11's header-only functions and GoogleTest's expanded macros doubles the build for no
# run-time gain. Floating-point results do not depend on the level (nothing uses -ffast-math).
function(psm_driver_code target)
  target_compile_options(${target} PRIVATE
      $<$<AND:$<CXX_COMPILER_ID:GNU,Clang>,$<CONFIG:Release,RelWithDebInfo,MinSizeRel>>:-O1>)
endfunction()
