cmake_minimum_required(VERSION 3.21)
project(energyaction VERSION 0.1.0 LANGUAGES CXX)

# ---------------------------------------------------------------- options
option(EA_BUILD_PYTHON "Build the Python extension energyaction._core" ON)
option(EA_BUILD_TESTS  "Build the GoogleTest C++ tests" OFF)
option(EA_WITH_EGL     "Build headless EGL cameras (OpenGL 4.5 via EGL)" ON)
option(EA_BULLET_DOUBLE "Use Bullet's double-precision build (same as pybullet)" ON)
option(EA_PORTABLE     "Build without -march=x86-64-v3 (AVX2/FMA), for CPUs older than about 2013" OFF)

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

# ---------------------------------------------------------------- targets (cpp/CMakeLists.txt)
if(EA_BUILD_TESTS)
  enable_testing()
endif()
add_subdirectory(cpp)
