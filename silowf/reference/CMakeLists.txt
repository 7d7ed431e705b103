# placeholder: replaced by the reference spherocylinder step
nanobind_add_module(_refstep NB_STATIC src/bindings.cpp)
install(TARGETS _refstep LIBRARY DESTINATION silowf/reference)
