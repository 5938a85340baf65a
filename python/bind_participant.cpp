// celeris._core.Participant: the adapter for Python codes (mirrors celeris/participant.hpp).
// Arrays cross without copies where the layout allows: write_data keeps a reference to a
// C-contiguous float64 array and hands its buffer to the adapter (valid until the next advance);
// view() returns a read-only numpy view of the received frame that keeps the frame alive.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <map>
#include <memory>
#include <string>

#include "celeris/participant.hpp"

namespace py = pybind11;

namespace {

struct PyParticipant {
  std::unique_ptr<celeris::Participant> p;
  std::map<std::string, py::array_t<double, py::array::c_style>> written;  // kept alive
};

template <typename T>
py::array_t<T, py::array::c_style> contiguous(const py::object& o, const char* what) {
  auto a = py::array_t<T, py::array::c_style | py::array::forcecast>::ensure(o);
  if (!a) throw py::type_error(std::string(what) + ": expected an array of numbers");
  return a;
}

}  // namespace

void bindParticipant(py::module_& m) {
  static py::exception<celeris::CommError> comm_error(m, "CommError", PyExc_RuntimeError);
  static py::exception<celeris::StopRequest> stop_request(m, "StopRequest", comm_error.ptr());
  static py::exception<celeris::UsageError> usage_error(m, "UsageError", PyExc_RuntimeError);
  py::register_exception_translator([](std::exception_ptr e) {
    try {
      if (e) std::rethrow_exception(e);
    } catch (const celeris::StopRequest& x) {
      PyErr_SetString(stop_request.ptr(), x.what());
    } catch (const celeris::CommError& x) {
      PyErr_SetString(comm_error.ptr(), x.what());
    } catch (const celeris::UsageError& x) {
      PyErr_SetString(usage_error.ptr(), x.what());
    }
  });

  py::class_<PyParticipant>(m, "Participant",
                            "One rank of a coupled solver (see celeris/participant.hpp).")
      .def(py::init([](const std::string& name, const std::string& scene, int rank, int size,
                       const std::string& endpoint, const std::vector<std::string>& overrides) {
             auto w = std::make_unique<PyParticipant>();
             w->p   = std::make_unique<celeris::Participant>(name, scene, rank, size, endpoint,
                                                             overrides);
             return w;
           }),
           py::arg("name"), py::arg("scene"), py::arg("rank") = 0, py::arg("size") = 1,
           py::arg("endpoint") = "", py::arg("overrides") = std::vector<std::string>{})
      .def_property_readonly("name", [](const PyParticipant& w) { return w.p->name(); })
      .def_property_readonly("rank", [](const PyParticipant& w) { return w.p->rank(); })
      .def_property_readonly("size", [](const PyParticipant& w) { return w.p->size(); })
      .def(
          "set_grid",
          [](PyParticipant& w, std::array<long, 3> lo, std::array<long, 3> hi) {
            w.p->setGrid(lo, hi);
          },
          py::arg("cell_lo"), py::arg("cell_hi"))
      .def(
          "set_mesh",
          [](PyParticipant& w, const py::object& node_id, const py::object& node_owned,
             const py::object& hex8, const py::object& element_id) {
            auto n = contiguous<int64_t>(node_id, "node_id");
            auto o = contiguous<uint8_t>(node_owned, "node_owned");
            auto h = contiguous<int64_t>(hex8, "hex8");
            auto e = contiguous<int64_t>(element_id, "element_id");
            w.p->setMesh({n.data(), static_cast<size_t>(n.size())},
                         {o.data(), static_cast<size_t>(o.size())},
                         {h.data(), static_cast<size_t>(h.size())},
                         {e.data(), static_cast<size_t>(e.size())});
          },
          py::arg("node_id"), py::arg("node_owned"), py::arg("hex8"), py::arg("element_id"))
      .def(
          "set_surface",
          [](PyParticipant& w, const py::object& faces, long version) {
            auto f = contiguous<int64_t>(faces, "faces");
            w.p->setSurface({f.data(), static_cast<size_t>(f.size())}, version);
          },
          py::arg("faces"), py::arg("version"))
      .def(
          "set_stable_time_step",
          [](PyParticipant& w, double dt) { w.p->setStableTimeStep(dt); }, py::arg("dt"))
      .def(
          "write_data",
          [](PyParticipant& w, const std::string& name, const py::object& values) {
            auto a = contiguous<double>(values, "values");  // no copy if already float64, C order
            w.p->writeData(name, {a.data(), static_cast<size_t>(a.size())});
            w.written[name] = a;
          },
          py::arg("name"), py::arg("values"),
          "Provide an array. A C-contiguous float64 array is read in place at advance() (no copy; "
          "keep it and change it in place, or write again); any other is converted once, here.")
      .def(
          "set_early_kinematics", [](PyParticipant& w) { w.p->setEarlyKinematics(); },
          "Mesh participant, before initialize(): this solver can send a step's node kinematics "
          "before its stress update (docs/protocol.md §4.4).")
      .def_property_readonly("early_kinematics_requested",
                             [](const PyParticipant& w) { return w.p->earlyKinematicsRequested(); })
      .def(
          "send_kinematics",
          [](PyParticipant& w, const py::object& x, const py::object& v, const py::object& a) {
            auto cx = contiguous<double>(x, "position");
            auto cv = contiguous<double>(v, "velocity");
            auto ca = contiguous<double>(a, "acceleration");
            py::gil_scoped_release release;
            w.p->sendKinematics({cx.data(), static_cast<size_t>(cx.size())},
                                {cv.data(), static_cast<size_t>(cv.size())},
                                {ca.data(), static_cast<size_t>(ca.size())});
          },
          py::arg("position"), py::arg("velocity"), py::arg("acceleration"),
          "Once the step's positions, velocities and accelerations are final: sent early if the "
          "step asked for them (early_kinematics_requested), else nothing happens.")
      .def(
          "initialize", [](PyParticipant& w) { w.p->initialize(); },
          py::call_guard<py::gil_scoped_release>())
      .def_property_readonly("ongoing", [](const PyParticipant& w) { return w.p->ongoing(); })
      .def_property_readonly("time_step", [](const PyParticipant& w) { return w.p->timeStep(); })
      .def_property_readonly("time", [](const PyParticipant& w) { return w.p->time(); })
      .def_property_readonly("step", [](const PyParticipant& w) { return w.p->step(); })
      .def_property_readonly("needs_totals",
                             [](const PyParticipant& w) { return w.p->needsTotals(); })
      .def(
          "read_data",
          [](const PyParticipant& w, const std::string& name, py::object out) {
            py::array_t<double, py::array::c_style> a;
            if (out.is_none()) {
              const auto v = w.p->view(name);  // size check below via readData
              (void)v;
              throw py::value_error("read_data needs out= (an array of the local block's size); "
                                    "use view() for the received array without a copy");
            }
            a = py::array_t<double, py::array::c_style>::ensure(out);
            if (!a || !a.writeable()) {
              throw py::type_error("read_data: out must be a writeable C-contiguous float64 array");
            }
            w.p->readData(name, {a.mutable_data(), static_cast<size_t>(a.size())});
            return a;
          },
          py::arg("name"), py::arg("out"),
          "Copy a received array into `out` (the whole local block or all local nodes).")
      .def(
          "view",
          [](const PyParticipant& w, const std::string& name) {
            const auto v = w.p->view(name);
            auto owner   = new std::shared_ptr<const void>(w.p->viewOwner());
            py::capsule keep(owner, [](void* o) { delete static_cast<std::shared_ptr<const void>*>(o); });
            py::array_t<double> a({static_cast<py::ssize_t>(v.size())}, {sizeof(double)},
                                  v.data(), keep);
            py::detail::array_proxy(a.ptr())->flags &= ~py::detail::npy_api::NPY_ARRAY_WRITEABLE_;
            return a;
          },
          py::arg("name"),
          "The received array as sent, as a read-only view (no copy); it stays valid while the "
          "view lives.")
      .def(
          "advance",
          [](PyParticipant& w, double dt) {
            py::gil_scoped_release release;
            w.p->advance(dt);
          },
          py::arg("dt"),
          "Send the written arrays and wait for the next step (the GIL is released meanwhile).")
      .def("finalize", [](PyParticipant& w) { w.p->finalize(); })
      .def(
          "abort", [](PyParticipant& w, const std::string& reason) { w.p->abort(reason); },
          py::arg("reason"));
}
