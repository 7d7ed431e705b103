# placeholder: replaced by the cg implementation
nanobind_add_module(_core NB_STATIC src/bindings.cpp)
install(TARGETS _core LIBRARY DESTINATION cg)
