# Fails if a firmware image links any allocator or exception-handling symbol (the link-time
# --wrap guard should already have stopped such an image; this checks the final ELF itself), or any
# of libgcc's double-precision routines or newlib's floor and sqrt: lander_fw's straight-line
# helpers replace those (firmware/src/soft_double.cpp), so one linked in means a call that got past
# the --wrap list (a routine missing from LANDER_FW_SOFT_DOUBLE_HELPERS). -DLIBGCC_DOUBLE=ON allows
# them, for the image that times libgcc's routines beside lander's.
#   cmake -DNM=arm-none-eabi-nm -DELF=image.elf [-DLIBGCC_DOUBLE=ON] -P check_symbols.cmake
if(NOT NM OR NOT ELF)
  message(FATAL_ERROR "usage: cmake -DNM=nm -DELF=image.elf -P check_symbols.cmake")
endif()
execute_process(COMMAND "${NM}" --defined-only "${ELF}" OUTPUT_VARIABLE out RESULT_VARIABLE rc)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "${NM} failed on ${ELF}")
endif()
# C allocators and newlib's reentrant ones, sbrk, every operator new/delete (_Znw/_Zna/_Zdl/_Zda),
# the C++ exception runtime and unwinder, and libstdc++'s throw helpers.
set(forbidden "^(__wrap_|__real_)?(malloc|free|calloc|realloc|reallocf|memalign|aligned_alloc|posix_memalign|valloc|pvalloc|_malloc_r|_free_r|_calloc_r|_realloc_r|_memalign_r|_sbrk|_sbrk_r|sbrk|_Znw.*|_Zna.*|_Zdl.*|_Zda.*|__cxa_allocate_exception|__cxa_free_exception|__cxa_throw|__cxa_rethrow|__cxa_begin_catch|__cxa_end_catch|__cxa_get_exception_ptr|__cxa_current_exception_type|__cxa_bad_cast|__cxa_bad_typeid|__cxa_throw_bad_array_new_length|__gxx_personality_.*|_Unwind_.*|__gnu_unwind_.*|_ZSt[0-9]+__throw_.*|_ZN9__gnu_cxx[0-9]+__throw_.*)$")
set(libgcc_double "^(__aeabi_(dadd|dsub|drsub|dmul|ddiv|dneg|i2d|ui2d|l2d|ul2d|f2d|d2f|d2iz|d2uiz|d2lz|d2ulz|dcmp[a-z]+|cdcmp[a-z]+|cdrcmple)|__(add|sub|mul|div|neg)df3|__float(un)?(si|di)df|__extendsfdf2|__truncdfsf2|__fix(uns)?df(si|di)|__(cmp|eq|ne|lt|le|gt|ge|unord)df2|floor|sqrt)$")
string(REPLACE "\n" ";" lines "${out}")
set(found "")
set(unwrapped "")
set(count 0)
foreach(line IN LISTS lines)
  if(line MATCHES "^[0-9a-fA-F]+ [A-Za-z] (.+)$")
    math(EXPR count "${count} + 1")
    set(symbol "${CMAKE_MATCH_1}")  # a failed MATCHES below clears CMAKE_MATCH_1
    if(symbol MATCHES "${forbidden}")
      list(APPEND found "${symbol}")
    elseif(NOT LIBGCC_DOUBLE AND symbol MATCHES "${libgcc_double}")
      list(APPEND unwrapped "${symbol}")
    endif()
  endif()
endforeach()
if(count EQUAL 0)
  message(FATAL_ERROR "no symbols read from ${ELF}")
endif()
if(found)
  list(JOIN found ", " names)
  message(FATAL_ERROR "${ELF}: allocator or exception symbols linked in: ${names}")
endif()
if(unwrapped)
  list(JOIN unwrapped ", " names)
  message(FATAL_ERROR "${ELF}: libgcc's or newlib's double routines linked in, in place of lander_fw's "
    "soft-float helpers (add them to LANDER_FW_SOFT_DOUBLE_HELPERS): ${names}")
endif()
get_filename_component(name "${ELF}" NAME)
message("${name}: ${count} symbols, no allocator or exception symbol, no libgcc double routine")
