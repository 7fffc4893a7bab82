// armlaws.sim._advance: the physics steps of one control period in one call.
//
// The hot path of armlaws.sim.loop (``_inline_stepper``) in compiled code: for each of the
// period's physics steps (from step ``first``), eq. (10) by RNEA on the controller's model
// (after the first step, whose torque the loop computed at the sample; never, with ``hold``:
// linearize_at = "control" holds that torque), the plant by ABA on the plant's model (WORLD
// convention, as armlaws.sim.plant.ABA_CONVENTION), then semi-implicit Euler, v += dt a and
// q += dt v (revolute and prismatic joints only: nq == nv). RNEA and ABA are Pinocchio's own
// compiled instantiations (Eigen::Ref arguments, the ones its Python bindings call), so the
// dynamics are exactly those of pinocchio.rnea / pinocchio.aba. The Euler update rounds as the
// Python loop's BLAS daxpy does on this machine: once (a fused multiply-add, std::fma) when
// ``fused`` is true, as OpenBLAS's kernels do on CPUs with FMA, twice otherwise (armlaws.sim.
// compiled probes which). So the trajectory is the Python stepper's bit for bit. Python-level
// call overhead, about 1.8 us per physics step, is what this saves.
// Given joint bounds (the plant's joint stops), it returns after the first step that ends with a
// joint past one (q > upper or q < lower, the test of armlaws.sim.joint_stops), so that the loop
// applies the stop there and resumes: a run that never reaches a limit takes the same steps as
// one without stops, bit for bit.
//
// The extension is optional: armlaws.sim.compiled loads it when it was built against the
// Pinocchio that is running, and the loop falls back to the Python stepper otherwise.

#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <boost/python.hpp>
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/multibody.hpp>

#include <cmath>
#include <cstdio>
#include <exception>
#include <string>

namespace {

namespace bp = boost::python;
using Model = pinocchio::Model;
using Data = pinocchio::Data;
using Vector = Eigen::VectorXd;
using ConstRef = Eigen::Ref<const Vector>;
using Map = Eigen::Map<Vector>;

// The C++ object a pinocchio.Model / pinocchio.Data wraps, or nullptr (boost.python's registry,
// shared with pinocchio's own bindings through libboost_python).
template <class T>
T * unwrap(PyObject * object)
{
  return static_cast<T *>(
    bp::converter::get_lvalue_from_python(object, bp::converter::registered<T>::converters));
}

// A float64 C-contiguous vector of length n, or a Python error (false).
class Buffer
{
public:
  Buffer(const char * name, PyObject * object, Py_ssize_t n, bool writable)
  {
    int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(object, &view_, flags) != 0)
    {
      PyErr_Clear();
      PyErr_Format(
        PyExc_TypeError, "%s must be a %scontiguous float64 array", name, writable ? "writable " : "");
      return;
    }
    held_ = true;
    if (view_.format == nullptr || std::string(view_.format) != "d" || view_.ndim != 1
        || view_.shape[0] != n)
    {
      PyErr_Format(PyExc_ValueError, "%s must be a float64 vector of length %zd", name, n);
      return;
    }
    ok_ = true;
  }
  ~Buffer()
  {
    if (held_)
      PyBuffer_Release(&view_);
  }
  Buffer(const Buffer &) = delete;
  Buffer & operator=(const Buffer &) = delete;

  bool ok() const
  {
    return ok_;
  }
  Map map() const
  {
    return Map(static_cast<double *>(view_.buf), view_.shape[0]);
  }

private:
  Py_buffer view_{};
  bool held_ = false;
  bool ok_ = false;
};

const char ADVANCE_DOC[] =
  "advance(control_model, control_data, plant_model, plant_data, q, v, u, tau, a_des, dt, substeps,\n"
  "        first=0, lower=None, upper=None, fused=False, hold=False) -> int\n"
  "\n"
  "The physics steps of one control period, q and v updated in place: step 0 applies tau (the\n"
  "torque of eq. (10) at the sample), every later step recomputes eq. (10) by RNEA on the\n"
  "controller's model with a_des = u - v - q into the scratch vector a_des; the plant's\n"
  "acceleration is ABA (WORLD convention) on the plant's model; then v += dt a, q += dt v.\n"
  "Steps first .. substeps - 1 run; with lower and upper [rad] it returns after the first step\n"
  "that ends with q > upper or q < lower: that step's number, counted from 1; 0 when the steps\n"
  "ran to the end without one. fused: the Euler update as fused multiply-adds (one rounding).\n"
  "hold: tau for every step, no RNEA (the torque held over the period; the controller's model\n"
  "and data are then not used).\n"
  "dt [s] > 0, 0 <= first < substeps; all vectors float64, contiguous, of length nv (nq == nv).";

PyObject * advance(PyObject *, PyObject * args)
{
  PyObject *cm_object, *cd_object, *pm_object, *pd_object;
  PyObject *q_object, *v_object, *u_object, *tau_object, *a_object;
  PyObject *lower_object = Py_None, *upper_object = Py_None;
  double dt;
  long substeps, first = 0;
  int fused = 0, hold = 0;
  if (!PyArg_ParseTuple(
        args, "OOOOOOOOOdl|lOOpp:advance", &cm_object, &cd_object, &pm_object, &pd_object, &q_object,
        &v_object, &u_object, &tau_object, &a_object, &dt, &substeps, &first, &lower_object,
        &upper_object, &fused, &hold))
    return nullptr;
  Model * cm = unwrap<Model>(cm_object);
  Data * cd = unwrap<Data>(cd_object);
  Model * pm = unwrap<Model>(pm_object);
  Data * pd = unwrap<Data>(pd_object);
  if (!cm || !cd || !pm || !pd)
  {
    PyErr_SetString(
      PyExc_TypeError, "advance takes a pinocchio Model and Data for the controller, then for the plant");
    return nullptr;
  }
  const Py_ssize_t n = pm->nv;
  if (pm->nq != pm->nv || cm->nq != pm->nq || cm->nv != pm->nv)
  {
    PyErr_Format(
      PyExc_ValueError, "advance needs nq == nv on both models (got controller %d/%d, plant %d/%d)",
      cm->nq, cm->nv, pm->nq, pm->nv);
    return nullptr;
  }
  if (!(std::isfinite(dt) && dt > 0.0) || substeps < 1 || first < 0 || first >= substeps)
  {
    char message[200];  // PyErr_Format has no %g
    std::snprintf(
      message, sizeof message,
      "advance needs finite dt > 0 [s] and 0 <= first < substeps (got dt=%g, first=%ld, substeps=%ld)", dt,
      first, substeps);
    PyErr_SetString(PyExc_ValueError, message);
    return nullptr;
  }
  Buffer q("q", q_object, n, true), v("v", v_object, n, true), u("u", u_object, n, false),
    tau("tau", tau_object, n, false), a_des("a_des", a_object, n, true);
  if (!(q.ok() && v.ok() && u.ok() && tau.ok() && a_des.ok()))
    return nullptr;
  const bool bounded = lower_object != Py_None || upper_object != Py_None;
  if (bounded && (lower_object == Py_None || upper_object == Py_None))
  {
    PyErr_SetString(PyExc_TypeError, "advance takes both lower and upper, or neither");
    return nullptr;
  }
  // unbounded: views of q itself, never read
  Buffer lower("lower", bounded ? lower_object : q_object, n, false),
    upper("upper", bounded ? upper_object : q_object, n, false);
  if (!(lower.ok() && upper.ok()))
    return nullptr;
  const Map lo = lower.map(), hi = upper.map();

  Map qm = q.map(), vm = v.map(), um = u.map(), taum = tau.map(), am = a_des.map();
  const ConstRef qr(qm), vr(vm), ur(um), tau0(taum), ar(am);
  std::string error;
  long hit = 0;
  Py_BEGIN_ALLOW_THREADS;
  try
  {
    for (long i = first; i < substeps; ++i)
    {
      const bool recompute = i && !hold;
      if (recompute)
      {
        am = um - vm;
        am -= qm;  // eq. (10): a = u_c - v - q, in the Python loop's order
        pinocchio::rnea(*cm, *cd, qr, vr, ar);
      }
      const ConstRef torque(recompute ? ConstRef(cd->tau) : tau0);
      pinocchio::aba(*pm, *pd, qr, vr, torque, pinocchio::Convention::WORLD);
      if (fused)
      {
        for (Py_ssize_t j = 0; j < n; ++j)  // semi-implicit Euler: v += dt a,
          vm[j] = std::fma(dt, pd->ddq[j], vm[j]);
        for (Py_ssize_t j = 0; j < n; ++j)  // then q += dt v
          qm[j] = std::fma(dt, vm[j], qm[j]);
      }
      else
      {
        vm += dt * pd->ddq;
        qm += dt * vm;
      }
      if (bounded && ((qm.array() > hi.array()) || (qm.array() < lo.array())).any())
      {
        hit = i + 1;
        break;
      }
    }
  }
  catch (const std::exception & exc)
  {
    error = exc.what();
    if (error.empty())
      error = "unknown Pinocchio error";
  }
  Py_END_ALLOW_THREADS;
  if (!error.empty())
  {
    PyErr_SetString(PyExc_RuntimeError, error.c_str());
    return nullptr;
  }
  return PyLong_FromLong(hit);
}

PyMethodDef METHODS[] = {
  {"advance", advance, METH_VARARGS, ADVANCE_DOC}, {nullptr, nullptr, 0, nullptr}};

PyModuleDef MODULE = {
  PyModuleDef_HEAD_INIT, "_advance",
  "The compiled physics steps of one control period (see armlaws.sim.compiled).", -1, METHODS};

}  // namespace

PyMODINIT_FUNC PyInit__advance(void)
{
  PyObject * module = PyModule_Create(&MODULE);
  if (module == nullptr)
    return nullptr;
  // What it was compiled against: armlaws.sim.compiled refuses a different Pinocchio at run time.
  if (PyModule_AddStringConstant(module, "pinocchio_version", PINOCCHIO_VERSION) != 0)
  {
    Py_DECREF(module);
    return nullptr;
  }
  return module;
}
