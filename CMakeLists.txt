cmake_minimum_required(VERSION 3.21)
project(energyaction VERSION 0.1.0 LANGUAGES CXX)

# ---------------------------------------------------------------- options
option(EA_BUILD_PYTHON "Build the Python extension energyaction._core" ON)
option(EA_BUILD_TESTS  "Build the GoogleTest C++ tests" OFF)
option(EA_WITH_EGL     "Build headless EGL cameras (OpenGL 4.5 via EGL)" ON)
option(EA_BULLET_DOUBLE "Use Bullet's double-precision build (same as pybullet)" ON)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "" FORCE)
endif()
find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM AND NOT CMAKE_CXX_COMPILER_LAUNCHER)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
endif()

# ---------------------------------------------------------------- dependencies
# Every missing system dependency stops the configure step with the Debian 12 package that
# provides it (README "Install": one apt line with all of them).
function(ea_require found what debian_packages)
  if(NOT ${found})
    message(FATAL_ERROR "${what} not found. On Debian/Ubuntu install it with:\n"
                        "  sudo apt-get install ${debian_packages}\n"
                        "(README.md, section Install, lists every package the build needs.)")
  endif()
endfunction()

find_package(Eigen3 3.3 QUIET NO_MODULE)
ea_require(Eigen3_FOUND "Eigen 3.3+ (Eigen3Config.cmake)" "libeigen3-dev")
find_package(urdfdom QUIET)
ea_require(urdfdom_FOUND "urdfdom (urdfdomConfig.cmake)" "liburdfdom-dev")
# TinyXML (a dependency of liburdfdom-dev): the sim reads URDF extensions urdfdom drops (<contact>, <capsule>).
find_path(EA_TINYXML_INCLUDE tinyxml.h)
find_library(EA_TINYXML_LIB NAMES tinyxml)
ea_require(EA_TINYXML_INCLUDE "TinyXML header tinyxml.h" "libtinyxml-dev")
ea_require(EA_TINYXML_LIB "TinyXML library (libtinyxml)" "libtinyxml-dev")

if(EA_BULLET_DOUBLE)
  set(EA_BULLET_SUFFIX "-float64")
else()
  set(EA_BULLET_SUFFIX "")
endif()
find_path(BULLET_INCLUDE btBulletDynamicsCommon.h PATH_SUFFIXES bullet)
ea_require(BULLET_INCLUDE "Bullet physics headers (btBulletDynamicsCommon.h)" "libbullet-dev")
set(EA_BULLET_LIBS)
foreach(lib BulletDynamics BulletCollision LinearMath)
  find_library(EA_${lib}_LIB NAMES ${lib}${EA_BULLET_SUFFIX})
  ea_require(EA_${lib}_LIB "Bullet library ${lib}${EA_BULLET_SUFFIX}" "libbullet-dev")
  list(APPEND EA_BULLET_LIBS ${EA_${lib}_LIB})
endforeach()

find_path(OPENCV_INCLUDE opencv2/core.hpp PATH_SUFFIXES opencv4)
ea_require(OPENCV_INCLUDE "OpenCV headers (opencv2/core.hpp)"
           "libopencv-core-dev libopencv-imgproc-dev libopencv-imgcodecs-dev")
set(EA_OPENCV_LIBS)
foreach(lib opencv_core opencv_imgproc opencv_imgcodecs)
  find_library(EA_${lib}_LIB NAMES ${lib})
  string(REPLACE "_" "-" _ea_pkg "lib${lib}-dev")
  ea_require(EA_${lib}_LIB "OpenCV library ${lib}" "${_ea_pkg}")
  list(APPEND EA_OPENCV_LIBS ${EA_${lib}_LIB})
endforeach()

if(EA_WITH_EGL)
  set(OpenGL_GL_PREFERENCE GLVND)
  find_package(OpenGL COMPONENTS OpenGL EGL)
  if(NOT OpenGL_EGL_FOUND OR NOT OpenGL_OpenGL_FOUND)
    message(WARNING "EGL/OpenGL not found: building without cameras (EA_WITH_EGL=OFF). For cameras install "
                    "libegl-dev libgl-dev (headers) and libegl-mesa0 libgl1-mesa-dri (software rendering).")
    set(EA_WITH_EGL OFF)
  endif()
endif()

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
target_include_directories(energyaction_core SYSTEM PUBLIC ${BULLET_INCLUDE} ${OPENCV_INCLUDE} ${urdfdom_INCLUDE_DIRS})
target_link_libraries(energyaction_core PUBLIC Eigen3::Eigen ${urdfdom_LIBRARIES} ${EA_TINYXML_LIB} ${EA_BULLET_LIBS} ${EA_OPENCV_LIBS})
target_compile_definitions(energyaction_core PUBLIC EA_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
if(EA_BULLET_DOUBLE)
  target_compile_definitions(energyaction_core PUBLIC BT_USE_DOUBLE_PRECISION)
endif()
if(EA_WITH_EGL)
  target_compile_definitions(energyaction_core PUBLIC EA_WITH_EGL=1)
  target_link_libraries(energyaction_core PUBLIC OpenGL::EGL OpenGL::OpenGL)
endif()
target_compile_options(energyaction_core PRIVATE -Wall -Wextra -Wno-unused-parameter)
include(CheckCXXCompilerFlag)
check_cxx_compiler_flag(-march=x86-64-v3 EA_HAS_V3)
if(EA_HAS_V3 AND NOT EA_PORTABLE)
  # AVX2/FMA: every x86-64 CPU of the last decade. Set -DEA_PORTABLE=ON for older machines.
  target_compile_options(energyaction_core PUBLIC -march=x86-64-v3)
endif()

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
  enable_testing()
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
