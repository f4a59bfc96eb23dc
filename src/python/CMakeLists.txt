# The Python module `colonray` (docs/python.md): a thin pybind11 layer over the
# pipeline (no logic of its own). It is laid out as a package in <build>/python/colonray
# (PYTHONPATH=<build>/python) and installed the same way under COLONRAY_PYTHON_INSTALL_DIR.
set(COLONRAY_PYTHON_DIR "${PROJECT_BINARY_DIR}/python")
set(COLONRAY_PYTHON_INSTALL_DIR "lib/python${Python3_VERSION_MAJOR}.${Python3_VERSION_MINOR}/dist-packages"
  CACHE STRING "Where cmake --install puts the colonray package (relative to the prefix)")

# NO_EXTRAS: no LTO (the static libraries are not LTO objects) and no strip.
pybind11_add_module(colonray_python MODULE NO_EXTRAS
  module.cpp         # exceptions, volumes, phantom, scenes
  session.cpp        # Session: render, mesh, compare, candidates, centerline, timings
  native_call.cpp    # GIL release and Ctrl-C around native work
)
target_link_libraries(colonray_python PRIVATE colonray_pipeline colonray_build_flags)
target_include_directories(colonray_python PRIVATE ${PROJECT_SOURCE_DIR})
set_target_properties(colonray_python PROPERTIES
  OUTPUT_NAME _native
  LIBRARY_OUTPUT_DIRECTORY "${COLONRAY_PYTHON_DIR}/colonray")

# The pure-Python part of the package (re-exports, stubs, the PEP 561 marker), copied
# beside the extension so the build tree is importable as it is.
set(COLONRAY_PYTHON_FILES __init__.py __init__.pyi py.typed)
foreach(f IN LISTS COLONRAY_PYTHON_FILES)
  configure_file(colonray/${f} "${COLONRAY_PYTHON_DIR}/colonray/${f}" COPYONLY)
endforeach()
list(TRANSFORM COLONRAY_PYTHON_FILES PREPEND "${CMAKE_CURRENT_SOURCE_DIR}/colonray/")

install(TARGETS colonray_python LIBRARY DESTINATION "${COLONRAY_PYTHON_INSTALL_DIR}/colonray")
# The OpenImageIO module (src/io/oiio_module.h) beside the extension, where it looks first.
install(TARGETS colonray_oiio LIBRARY DESTINATION "${COLONRAY_PYTHON_INSTALL_DIR}/colonray")
install(FILES ${COLONRAY_PYTHON_FILES} DESTINATION "${COLONRAY_PYTHON_INSTALL_DIR}/colonray")
