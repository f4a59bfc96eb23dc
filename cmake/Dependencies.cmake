# Every dependency comes from a Debian 12 package (scripts/lib/deps.sh installs them).
# Facts and pitfalls behind the choices below are in shared/LIBS.md.

find_package(Threads REQUIRED)
find_package(TBB CONFIG REQUIRED)
find_package(glm CONFIG REQUIRED)
find_package(nlohmann_json CONFIG REQUIRED)
find_package(tomlplusplus CONFIG REQUIRED)
find_package(CLI11 CONFIG REQUIRED)
find_package(embree 3 CONFIG REQUIRED)
# OpenMesh has no version file; CONFIG mode keeps CGAL's FindOpenMesh out of the way.
find_package(OpenMesh CONFIG REQUIRED)
find_package(Eigen3 CONFIG REQUIRED)
find_package(CGAL CONFIG REQUIRED)
find_package(OpenImageIO CONFIG REQUIRED)
find_package(ITK 5.2 REQUIRED COMPONENTS ITKIOImageBase ITKIONIFTI ITKIONRRD ITKIOMeta ITKIOGDCM ITKIORAW
  ITKAnisotropicSmoothing)

# Debian's OpenImageIO target names /usr/include/opencv4, which does not exist
# without libopencv-core-dev; drop that entry so the generate step succeeds.
foreach(prop INTERFACE_INCLUDE_DIRECTORIES INTERFACE_SYSTEM_INCLUDE_DIRECTORIES)
  get_target_property(dirs OpenImageIO::OpenImageIO ${prop})
  if(dirs)
    list(FILTER dirs EXCLUDE REGEX "opencv4")
    set_target_properties(OpenImageIO::OpenImageIO PROPERTIES ${prop} "${dirs}")
  endif()
endforeach()

if(COLONRAY_BUILD_TESTS)
  find_package(GTest CONFIG REQUIRED)
endif()
if(COLONRAY_BUILD_BENCH)
  find_package(benchmark CONFIG REQUIRED)
endif()

if(COLONRAY_BUILD_PYTHON)
  # Debian's numpy, pytest and matplotlib belong to /usr/bin/python3; a pyenv or venv
  # python3 earlier on PATH would have none of them (override with -DPython3_EXECUTABLE).
  if(NOT DEFINED Python3_EXECUTABLE AND EXISTS /usr/bin/python3)
    set(Python3_EXECUTABLE /usr/bin/python3 CACHE FILEPATH "Python the colonray module is built for")
  endif()
  find_package(Python3 REQUIRED COMPONENTS Interpreter Development.Module)
  # pybind11 finds Python through FindPython3 too (the one found above).
  set(PYBIND11_FINDPYTHON ON)
  find_package(pybind11 CONFIG REQUIRED)
endif()
