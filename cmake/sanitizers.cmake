# -DDRUMCAL_SANITIZERS=ON builds everything with ASan + UBSan (use a Debug or RelWithDebInfo build).
if(DRUMCAL_SANITIZERS)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()
