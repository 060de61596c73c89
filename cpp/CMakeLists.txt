# Targets of energyaction (included from the top-level CMakeLists.txt, which finds the
# dependencies). They live in this subdirectory so that their objects sit in <build>/cpp/CMakeFiles:
# scikit-build-core clears <build>/CMakeFiles and the cache whenever pip's isolated build
# environment moves (every plain `pip install .`), and objects kept here survive that, so a
# reinstall recompiles only what changed.
include(CheckCXXCompilerFlag)
check_cxx_compiler_flag(-march=x86-64-v3 EA_HAS_V3)
# Warnings and the instruction set of every energyaction library (the same flags everywhere, so a
# function gives the same floating-point results whichever library it is compiled into).
function(ea_library_flags target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wno-unused-parameter)
  if(EA_HAS_V3 AND NOT EA_PORTABLE)
    # AVX2/FMA: every x86-64 CPU of the last decade. Set -DEA_PORTABLE=ON for older machines.
    target_compile_options(${target} PUBLIC -march=x86-64-v3)
  endif()
endfunction()

# ---------------------------------------------------------------- URDF model (cpp/urdf)
# The one URDF parser and link-tree model, read by both kinematics (Chain) and sim (Scene): its own
# library so that neither layer depends on the other for it. Needs no Bullet, OpenCV or EGL.
file(GLOB EA_URDF_SOURCES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/cpp/urdf/*.cpp)
add_library(energyaction_urdf STATIC ${EA_URDF_SOURCES})
target_include_directories(energyaction_urdf PUBLIC ${CMAKE_SOURCE_DIR}/cpp)
target_include_directories(energyaction_urdf SYSTEM PUBLIC ${urdfdom_INCLUDE_DIRS} ${EA_TINYXML_INCLUDE})
target_link_libraries(energyaction_urdf PUBLIC Eigen3::Eigen ${urdfdom_LIBRARIES} ${EA_TINYXML_LIB})
ea_library_flags(energyaction_urdf)

# ---------------------------------------------------------------- core library
# Every subsystem lives in cpp/<subsystem>/ (headers and sources together).
file(GLOB EA_CORE_SOURCES CONFIGURE_DEPENDS
  ${CMAKE_SOURCE_DIR}/cpp/common/*.cpp
  ${CMAKE_SOURCE_DIR}/cpp/nn/*.cpp
  ${CMAKE_SOURCE_DIR}/cpp/denoise/*.cpp
  ${CMAKE_SOURCE_DIR}/cpp/compose/*.cpp
  ${CMAKE_SOURCE_DIR}/cpp/energy/*.cpp
  ${CMAKE_SOURCE_DIR}/cpp/kinematics/*.cpp
  ${CMAKE_SOURCE_DIR}/cpp/sim/*.cpp)
# cpp/render: *_egl.cpp only with EGL, *_noegl.cpp only without (clear "built without EGL" errors).
file(GLOB EA_RENDER_SOURCES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/cpp/render/*.cpp)
if(EA_WITH_EGL)
  list(FILTER EA_RENDER_SOURCES EXCLUDE REGEX "_noegl\\.cpp$")
else()
  list(FILTER EA_RENDER_SOURCES EXCLUDE REGEX "_egl\\.cpp$")
endif()

add_library(energyaction_core STATIC ${EA_CORE_SOURCES} ${EA_RENDER_SOURCES})
target_include_directories(energyaction_core PUBLIC ${CMAKE_SOURCE_DIR}/cpp)
target_include_directories(energyaction_core SYSTEM PUBLIC ${BULLET_INCLUDE} ${OPENCV_INCLUDE})
target_link_libraries(energyaction_core PUBLIC energyaction_urdf Eigen3::Eigen ${EA_BULLET_LIBS} ${EA_OPENCV_LIBS})
target_compile_definitions(energyaction_core PUBLIC EA_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
if(EA_BULLET_DOUBLE)
  target_compile_definitions(energyaction_core PUBLIC BT_USE_DOUBLE_PRECISION)
endif()
if(EA_WITH_EGL)
  target_compile_definitions(energyaction_core PUBLIC EA_WITH_EGL=1)
  target_link_libraries(energyaction_core PUBLIC OpenGL::EGL OpenGL::OpenGL)
endif()
ea_library_flags(energyaction_core)

# ---------------------------------------------------------------- python extension
if(EA_BUILD_PYTHON)
  set(PYBIND11_FINDPYTHON ON)
  find_package(Python 3.9 COMPONENTS Interpreter Development.Module)
  ea_require(Python_FOUND "Python 3.9+ headers (Python.h)" "python3-dev")
  if(NOT pybind11_DIR)
    execute_process(COMMAND ${Python_EXECUTABLE} -m pybind11 --cmakedir
                    OUTPUT_VARIABLE pybind11_DIR OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
  endif()
  find_package(pybind11 CONFIG QUIET)
  if(NOT pybind11_FOUND)
    message(FATAL_ERROR "pybind11 not found: pip install 'pybind11>=2.12' (pip install . brings it itself)")
  endif()
  # pip's build isolation puts pybind11 in a new temporary folder on every install; compiling
  # against a copy at a fixed path in the build dir (files rewritten only when they differ) keeps
  # the compile commands identical, so a reinstall reuses the cached objects of build/<wheel_tag>.
  get_target_property(_ea_pyb_inc pybind11::pybind11_headers INTERFACE_INCLUDE_DIRECTORIES)
  if(_ea_pyb_inc AND EXISTS "${_ea_pyb_inc}/pybind11/pybind11.h")
    set(_ea_pyb_copy "${CMAKE_BINARY_DIR}/pybind11-include")
    file(GLOB_RECURSE _ea_pyb_headers RELATIVE "${_ea_pyb_inc}" "${_ea_pyb_inc}/pybind11/*")
    foreach(h ${_ea_pyb_headers})
      get_filename_component(_ea_dir "${_ea_pyb_copy}/${h}" DIRECTORY)
      file(MAKE_DIRECTORY "${_ea_dir}")
      file(COPY_FILE "${_ea_pyb_inc}/${h}" "${_ea_pyb_copy}/${h}" ONLY_IF_DIFFERENT)
    endforeach()
    set_target_properties(pybind11::pybind11_headers PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_ea_pyb_copy}")
  endif()
  file(GLOB EA_BIND_SOURCES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/cpp/bindings/*.cpp)
  pybind11_add_module(_core ${EA_BIND_SOURCES})
  target_link_libraries(_core PRIVATE energyaction_core)
  if(SKBUILD)
    install(TARGETS _core LIBRARY DESTINATION energyaction)
    install(DIRECTORY ${CMAKE_SOURCE_DIR}/scenes/ DESTINATION energyaction/scenes)
  else()
    # Development build: point ENERGYACTION_CORE_DIR at this directory (see README).
    set_target_properties(_core PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/core)
  endif()
endif()

# ---------------------------------------------------------------- C++ tests
if(EA_BUILD_TESTS)
  find_package(GTest QUIET)
  ea_require(GTest_FOUND "GoogleTest (EA_BUILD_TESTS=ON)" "libgtest-dev")
  include(GoogleTest)
  file(GLOB EA_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/tests/cpp/test_*.cpp)
  foreach(src ${EA_TEST_SOURCES})
    get_filename_component(name ${src} NAME_WE)
    add_executable(${name} ${src})
    target_link_libraries(${name} PRIVATE energyaction_core GTest::gtest_main)
    gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
  endforeach()
endif()
