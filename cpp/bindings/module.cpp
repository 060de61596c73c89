// energyaction._core: one bind_<subsystem>() per subsystem, each in its own bind_<subsystem>.cpp,
// declared here and called in the module body below.
#include <pybind11/pybind11.h>

#include "common/version.hpp"

namespace py = pybind11;

void bind_kinematics(py::module_& m);
void bind_nn(py::module_& m);
void bind_denoise(py::module_& m);
void bind_compose(py::module_& m);
void bind_energy(py::module_& m);
void bind_sim(py::module_& m);
void bind_render(py::module_& m);

PYBIND11_MODULE(_core, m) {
  m.doc() = "energyaction C++ core (energies, composition, denoisers, kinematics, Bullet scene, EGL cameras)";
  m.attr("__version__") = ea::version();
#ifdef EA_WITH_EGL
  m.attr("with_egl") = true;
#else
  m.attr("with_egl") = false;
#endif
  // Order matters: denoise binds the Field base class used by compose and energy; kinematics
  // and nn types are used by energy and sim.
  { py::module_ sub = m.def_submodule("kinematics"); bind_kinematics(sub); }
  { py::module_ sub = m.def_submodule("nn"); bind_nn(sub); }
  { py::module_ sub = m.def_submodule("denoise"); bind_denoise(sub); }
  { py::module_ sub = m.def_submodule("compose"); bind_compose(sub); }
  { py::module_ sub = m.def_submodule("energy"); bind_energy(sub); }
  { py::module_ sub = m.def_submodule("sim"); bind_sim(sub); }
  { py::module_ sub = m.def_submodule("render"); bind_render(sub); }  // after sim (renders a sim::Scene)
}
