// armlaws.sim._advance: the physics steps of one control period, for N columns, in one call.
//
// The written-out stepper of armlaws.sim.stepping (``_inline``) in compiled code. For each active
// column (a row of the (N, nv) state) and each of the period's physics steps: eq. (10) by RNEA on
// the controller's model, a = (u - v) - q (after the first step, whose torque the loop computed
// at the sample; never, with ``hold``: linearize_at = "control" holds that torque), the torque
// clipped at the effort limits when the plant saturates (its one torque hook), the plant by
// ABA on the plant's model (WORLD convention, as armlaws.sim.plant.ABA_CONVENTION), semi-implicit
// Euler v = v + dt a, q = q + dt v (nq == nv), then the joint stops of armlaws.sim.joint_stops:
// a joint past a limit is recorded (warn) or put at its stop, its speed into it removed by the
// impulse dv = M^-1 e_J lambda (enforce), with the same records.
//
// Bit for bit the Python stepper's, by construction: RNEA, ABA and computeMinverse are
// Pinocchio's own (its compiled instantiations where it has them, Eigen::Ref arguments, the ones
// its Python bindings call), and every other operation is the Python stepper's in the same order
// with IEEE-754 double rounding: setup.py builds this file with -ffp-contract=off, so no multiply
// and add are fused (numpy never fuses them either), and the impulse's small solve is the
// Gaussian elimination written out in armlaws.sim.joint_stops._solve. No BLAS is called.
//
// Columns run on ``len(control_datas)`` threads (std::thread, one Data pair and one block of
// columns each), the GIL released. The extension is optional: armlaws.sim.compiled loads it when it was built against
// the Pinocchio that is running, and the loop falls back to the Python stepper otherwise.

#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <boost/python.hpp>
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/multibody.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <exception>
#include <stdexcept>
#include <memory>
#include <string>
#include <thread>
#include <vector>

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

// A C-contiguous array of ``format`` ("d" float64, "q"/"l" int64, "B" uint8) and the given
// shape, or a Python error (ok() false).
class Buffer
{
public:
  Buffer(const char * name, PyObject * object, const char * kind, Py_ssize_t rows, Py_ssize_t cols,
         bool writable)
  {
    int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(object, &view_, flags) != 0)
    {
      PyErr_Clear();
      PyErr_Format(
        PyExc_TypeError, "%s must be a %scontiguous %s array", name, writable ? "writable " : "", kind);
      return;
    }
    held_ = true;
    const std::string format = view_.format ? view_.format : "";
    bool type_ok = false;
    if (std::string(kind) == "float64")
      type_ok = format == "d" && view_.itemsize == 8;
    else if (std::string(kind) == "int64")
      type_ok = (format == "q" || format == "l") && view_.itemsize == 8;
    else
      type_ok = (format == "B" || format == "?") && view_.itemsize == 1;
    const bool shape_ok = cols < 0 ? (view_.ndim == 1 && view_.shape[0] == rows)
                                   : (view_.ndim == 2 && view_.shape[0] == rows && view_.shape[1] == cols);
    if (!type_ok || !shape_ok)
    {
      if (cols < 0)
        PyErr_Format(PyExc_ValueError, "%s must be a %s vector of length %zd", name, kind, rows);
      else
        PyErr_Format(PyExc_ValueError, "%s must be a %s array of shape (%zd, %zd)", name, kind, rows, cols);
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
  template <class T>
  T * data() const
  {
    return static_cast<T *>(view_.buf);
  }

private:
  Py_buffer view_{};
  bool held_ = false;
  bool ok_ = false;
};

// The joint stops' bounds, per-column settings and records (armlaws.sim.joint_stops.JointStops).
struct Stops
{
  const double * lower;
  const double * upper;
  const uint8_t * enforced;  // (N,)
  const double * restitution;  // (N,)
  double * first_time;  // (N, nv), NaN: none yet
  int64_t * side;  // (N, nv): -1 lower, +1 upper
  double * worst;  // (N, nv)
  int64_t * steps;  // (N, nv)
  double * impact;  // (N, nv)
  double * energy;  // (N,)
};

// JointStops._record: joints J of column c at time t, at positions q.
void record(const Stops & s, Py_ssize_t nv, Py_ssize_t c, double t, const double * q, const std::vector<int> & J)
{
  for (int j : J)
  {
    const double lo = s.lower[j], hi = s.upper[j], x = q[j];
    const double excess = std::max(std::max(x - hi, lo - x), 0.0);  // Python's max(x - hi, lo - x, 0.0)
    const Py_ssize_t k = c * nv + j;
    if (std::isnan(s.first_time[k]))
    {
      s.first_time[k] = t;
      s.side[k] = x >= hi ? 1 : -1;
    }
    if (excess > s.worst[k])
      s.worst[k] = excess;
    s.steps[k] += 1;
  }
}

// JointStops._solve: A^-1 b by Gaussian elimination without pivoting, then back substitution.
std::vector<double> solve(std::vector<std::vector<double>> a, std::vector<double> b)
{
  const size_t n = b.size();
  for (size_t p = 0; p < n; ++p)
    for (size_t r = p + 1; r < n; ++r)
    {
      const double f = a[r][p] / a[p][p];
      for (size_t k = p; k < n; ++k)
        a[r][k] = a[r][k] - f * a[p][k];
      b[r] = b[r] - f * b[p];
    }
  std::vector<double> w(n, 0.0);
  for (size_t r = n; r-- > 0;)
  {
    double sum = b[r];
    for (size_t k = r + 1; k < n; ++k)
      sum = sum - a[r][k] * w[k];
    w[r] = sum / a[r][r];
  }
  return w;
}

// JointStops._apply_column: column c's joints past a limit after a step ending at time t.
void apply_stops(
  const Stops & s, const Model & model, Data & data, Py_ssize_t nv, Py_ssize_t c, double t, double * q, double * v)
{
  std::vector<int> J;
  for (Py_ssize_t j = 0; j < nv; ++j)
    if (q[j] > s.upper[j] || q[j] < s.lower[j])
      J.push_back(static_cast<int>(j));
  if (J.empty())
    return;
  if (!s.enforced[c])
  {
    record(s, nv, c, t, q, J);
    return;
  }
  std::vector<int> into;
  for (int j : J)
  {
    const bool above = q[j] > s.upper[j];
    q[j] = above ? s.upper[j] : s.lower[j];
    if (above ? (v[j] > 0.0) : (v[j] < 0.0))
      into.push_back(j);
  }
  record(s, nv, c, t, q, J);  // at the stop: excess 0
  if (into.empty())
    return;
  pinocchio::computeMinverse(model, data, Map(q, nv));
  const auto & upper_m = data.Minv;  // its upper triangle; the Python binding mirrors it
  auto M = [&](Py_ssize_t i, Py_ssize_t j) { return i <= j ? upper_m(i, j) : upper_m(j, i); };
  const double e = s.restitution[c];
  std::vector<double> out(v, v + nv);
  if (into.size() == 1)
  {
    const int j = into[0];
    const double vj = v[j];
    double & impact = s.impact[c * nv + j];
    impact = std::max(impact, std::fabs(vj));
    const double w = vj / M(j, j);
    s.energy[c] = s.energy[c] + 0.5 * (1.0 - e * e) * vj * w;
    const double scale = (1.0 + e) * w;
    for (Py_ssize_t i = 0; i < nv; ++i)
      out[i] = v[i] - scale * M(i, j);
  }
  else
  {
    std::vector<double> vJ;
    for (int j : into)
    {
      vJ.push_back(v[j]);
      double & impact = s.impact[c * nv + j];
      impact = std::max(impact, std::fabs(v[j]));
    }
    std::vector<std::vector<double>> A;
    for (int r : into)
    {
      std::vector<double> row;
      for (int k : into)
        row.push_back(M(r, k));
      A.push_back(row);
    }
    const std::vector<double> w = solve(A, vJ);
    double dot = 0.0;
    for (size_t k = 0; k < vJ.size(); ++k)
      dot = dot + vJ[k] * w[k];
    s.energy[c] = s.energy[c] + 0.5 * (1.0 - e * e) * dot;
    for (Py_ssize_t i = 0; i < nv; ++i)
    {
      double acc = 0.0;
      for (size_t k = 0; k < into.size(); ++k)
        acc = acc + M(i, into[k]) * w[k];
      out[i] = v[i] - (1.0 + e) * acc;
    }
  }
  std::copy(out.begin(), out.end(), v);
}

// The effort-limit saturation's limits and records (armlaws.sim.perturbations.saturation.Saturation).
struct Saturation
{
  const double * limit;  // (N, nv) [N m]
  int64_t * steps;  // (N, nv): physics steps clipped
  double * worst;  // (N, nv): the worst |tau| - limit [N m]
  double * first_time;  // (N,) [s], NaN: none yet
  int64_t * first_joint;  // (N,)
};

// Saturation.torque on column c at time t: tau clipped into out, the records updated (np.clip
// and np.maximum's NaN rules: a NaN torque counts as clipped, a NaN excess is kept).
void saturate(const Saturation & s, Py_ssize_t nv, Py_ssize_t c, double t, const double * tau, double * out)
{
  for (Py_ssize_t j = 0; j < nv; ++j)
  {
    const Py_ssize_t k = c * nv + j;
    const double hi = s.limit[k], lo = -hi, x = tau[j];
    double y = std::isnan(x) ? x : (x < lo ? lo : x);
    y = std::isnan(y) ? y : (y > hi ? hi : y);
    out[j] = y;
    if (!(y == x))
    {
      s.steps[k] += 1;
      const double excess = std::fabs(x) - hi;
      if (!std::isnan(s.worst[k]) && !(excess <= s.worst[k]))
        s.worst[k] = excess;
      if (std::isnan(s.first_time[c]))
      {
        s.first_time[c] = t;
        s.first_joint[c] = j;
      }
    }
  }
}

// The torque disturbances' slots (armlaws.sim.perturbations.disturbance.Disturbances, stacked):
// per slot s and column c its kind (0 none, 1 step, 2 pulse, 3 noise), start and end [s],
// magnitude [N m], the joints it acts on (1.0 or 0.0 per joint) and, for a noise, the table of
// its unit-variance samples drawn ahead (``table_length[s]`` of them, 0: none) at ``dts`` [s].
struct Disturbance
{
  Py_ssize_t slots, width;  // slots S; the tables' row length L (the longest)
  const int64_t * kind;  // (S, N)
  const double *start, *end, *magnitude, *dts;  // (S, N)
  const double * joints;  // (S, N, nv)
  const double * table;  // (S, N, L)
  const int64_t * table_length;  // (S,)
};

enum : long { STEP = 1, PULSE = 2, NOISE = 3 };

// Disturbances.torque on column c at time t: tau plus every slot's torque (Disturbances._columns:
// on = started and, but for a step, not ended; a noise's value interpolated linearly between its
// samples; each slot's term joints * where(on, value, 0), summed in slot order), into out.
void disturb(const Disturbance & d, Py_ssize_t n, Py_ssize_t nv, Py_ssize_t c, double t, const double * tau, double * out)
{
  for (Py_ssize_t j = 0; j < nv; ++j)
    out[j] = 0.0;  // no slot: np.zeros
  for (Py_ssize_t s = 0; s < d.slots; ++s)
  {
    const Py_ssize_t k = s * n + c;
    const int64_t kind = d.kind[k];
    const bool on = kind > 0 && t >= d.start[k] && (kind == STEP || t < d.end[k]);
    double value = d.magnitude[k];
    if (on && kind == NOISE)
    {
      const double x = (t - d.start[k]) / d.dts[k];
      const int64_t i = static_cast<int64_t>(x);  // numpy's astype(int): towards zero
      if (i + 1 >= d.table_length[s])
        throw std::runtime_error("a noise disturbance was sampled past the noise drawn ahead for it");
      const double w = x - static_cast<double>(i);
      const double * table = d.table + k * d.width;
      value = d.magnitude[k] * ((1.0 - w) * table[i] + w * table[i + 1]);
    }
    const double * joints = d.joints + k * nv;
    for (Py_ssize_t j = 0; j < nv; ++j)
    {
      const double term = joints[j] * (on ? value : 0.0);
      out[j] = s == 0 ? term : out[j] + term;
    }
  }
  for (Py_ssize_t j = 0; j < nv; ++j)
    out[j] = tau[j] + out[j];
}

// Saturation.limited on column c: tau clipped into out, no record (what the loop logs).
void clip(const Saturation & s, Py_ssize_t nv, Py_ssize_t c, const double * tau, double * out)
{
  for (Py_ssize_t j = 0; j < nv; ++j)
  {
    const double hi = s.limit[c * nv + j], lo = -hi, x = tau[j];
    const double y = std::isnan(x) ? x : (x < lo ? lo : x);
    out[j] = std::isnan(y) ? y : (y > hi ? hi : y);
  }
}

// One torque hook of the plant, in the order the plant applies them.
struct Hook
{
  const Saturation * saturation;  // or
  const Disturbance * disturbance;
};

struct Period
{
  const Model * cm;
  const Model * pm;
  double *q, *v;
  const uint8_t * active;
  Py_ssize_t n, nv;
  double dt;
  long substeps;
  bool hold;
  const Stops * stops;
  std::vector<Hook> hooks;
};

// The period of column c from time t0 [s] (u: its held u_c, tau0: the torque of eq. (10) at
// the sample), on one thread's Data pair; a_des, work[0], work[1]: scratch of nv each.
void period_column(const Period & p, Data & cd, Data & pd, Py_ssize_t c, double t0, const double * u,
                   const double * tau0, Vector & a_des, Vector * work)
{
  const Py_ssize_t nv = p.nv;
  double * q = p.q + c * nv;
  double * v = p.v + c * nv;
  Map qm(q, nv), vm(v, nv);
  const ConstRef qr(qm), vr(vm);
  for (long i = 0; i < p.substeps; ++i)
  {
    const bool recompute = i && !p.hold;
    if (recompute)
    {
      for (Py_ssize_t j = 0; j < nv; ++j)
        a_des[j] = (u[j] - v[j]) - q[j];  // eq. (10): a = u_c - v - q
      pinocchio::rnea(*p.cm, cd, qr, vr, ConstRef(a_des));
    }
    const double t = t0 + static_cast<double>(i) * p.dt;
    const double * torque = recompute ? cd.tau.data() : tau0;
    int next = 0;
    for (const Hook & hook : p.hooks)  // each hook takes the torque the one before it gave
    {
      double * out = work[next].data();
      if (hook.saturation)
        saturate(*hook.saturation, nv, c, t, torque, out);
      else
        disturb(*hook.disturbance, p.n, nv, c, t, torque, out);
      torque = out;
      next = 1 - next;
    }
    pinocchio::aba(*p.pm, pd, qr, vr, Eigen::Map<const Vector>(torque, nv), pinocchio::Convention::WORLD);
    for (Py_ssize_t j = 0; j < nv; ++j)  // semi-implicit Euler: v = v + dt a,
      v[j] = v[j] + p.dt * pd.ddq[j];
    for (Py_ssize_t j = 0; j < nv; ++j)  // then q = q + dt v
      q[j] = q[j] + p.dt * v[j];
    if (p.stops)
      apply_stops(*p.stops, *p.pm, pd, nv, c, t0 + static_cast<double>(i + 1) * p.dt, q, v);
  }
}

// One call of ``advance``: the period of columns [first, last) on one thread with its own Data
// pair (a block of rows: threads never write to the same cache line, as interleaved rows of 4
// joints would).
void run_columns(const Period & p, double t0, const double * u, const double * tau, Data & cd, Data & pd,
                 Py_ssize_t first, Py_ssize_t last)
{
  Vector a_des(p.nv), work[2] = {Vector(p.nv), Vector(p.nv)};
  for (Py_ssize_t c = first; c < last; ++c)
    if (!p.active || p.active[c])
      period_column(p, cd, pd, c, t0, u + c * p.nv, tau + c * p.nv, a_des, work);
}

const char ADVANCE_DOC[] =
  "advance(control_model, control_datas, plant_model, plant_datas, q, v, u, tau, dt, substeps, t0,\n"
  "        hold=False, active=None, stops=None, saturation=None) -> None\n"
  "\n"
  "The physics steps of one control period for every active column, q and v updated in place.\n"
  "q, v (writable), u, tau: float64 C-contiguous (N, nv), one row per column (nq == nv). Step 0\n"
  "applies tau (the torque of eq. (10) at the sample); every later step recomputes eq. (10) by\n"
  "RNEA on the controller's model with a = (u - v) - q (hold: tau for every step, no RNEA);\n"
  "the plant's acceleration is ABA (WORLD) on the plant's model; then v = v + dt a,\n"
  "q = q + dt v; then the joint stops at time t0 + (i + 1) dt. control_datas and plant_datas:\n"
  "lists of one Data per thread (equal lengths). active: uint8 (N,), 0 skips a column.\n"
  "stops: (lower (nv,), upper (nv,), enforced uint8 (N,), restitution (N,), first_time (N, nv),\n"
  "side int64 (N, nv), worst_excess (N, nv), steps int64 (N, nv), impact_speed (N, nv),\n"
  "energy (N,)), the records of armlaws.sim.joint_stops.JointStops, updated in place.\n"
  "saturation: (limit (N, nv), steps int64 (N, nv), worst_excess (N, nv), first_time (N,),\n"
  "first_joint int64 (N,)): the torque of every step clipped into [-limit, limit] before ABA at\n"
  "time t0 + i dt, the records of armlaws.sim.perturbations.saturation.Saturation updated in place.\n"
  "dt [s] > 0, substeps >= 1.";

// One array of a tuple argument: its name in messages, dtype, shape ((rows, cols); cols -1: 1-D) and
// whether it is written to.
struct Spec
{
  const char * name;
  const char * kind;
  Py_ssize_t rows, cols;
  bool writable;
};

// The arrays of the tuple argument ``tuple`` (of ``count`` items, as ``specs`` says), appended to
// ``held`` (which keeps their buffers for the call); false, with the Python error set, if one is not.
bool hold_tuple(
  PyObject * tuple, const char * message, const Spec * specs, Py_ssize_t count,
  std::vector<std::unique_ptr<Buffer>> & held)
{
  if (!PyTuple_Check(tuple) || PyTuple_Size(tuple) != count)
  {
    PyErr_SetString(PyExc_TypeError, message);
    return false;
  }
  for (Py_ssize_t i = 0; i < count; ++i)
  {
    held.emplace_back(new Buffer(
      specs[i].name, PyTuple_GetItem(tuple, i), specs[i].kind, specs[i].rows, specs[i].cols, specs[i].writable));
    if (!held.back()->ok())
      return false;
  }
  return true;
}

PyObject * advance(PyObject *, PyObject * args)
{
  PyObject *cm_object, *cds_object, *pm_object, *pds_object;
  PyObject *q_object, *v_object, *u_object, *tau_object;
  PyObject *active_object = Py_None, *stops_object = Py_None, *saturation_object = Py_None;
  double dt, t0;
  long substeps;
  int hold = 0;
  if (!PyArg_ParseTuple(
        args, "OOOOOOOOdld|pOOO:advance", &cm_object, &cds_object, &pm_object, &pds_object, &q_object,
        &v_object, &u_object, &tau_object, &dt, &substeps, &t0, &hold, &active_object, &stops_object,
        &saturation_object))
    return nullptr;
  Model * cm = unwrap<Model>(cm_object);
  Model * pm = unwrap<Model>(pm_object);
  if (!cm || !pm)
  {
    PyErr_SetString(PyExc_TypeError, "advance takes a pinocchio Model for the controller, then for the plant");
    return nullptr;
  }
  if (!PyList_Check(cds_object) || !PyList_Check(pds_object) || PyList_Size(cds_object) < 1
      || PyList_Size(cds_object) != PyList_Size(pds_object))
  {
    PyErr_SetString(PyExc_TypeError, "advance takes two lists of pinocchio Data of one length (one per thread)");
    return nullptr;
  }
  const Py_ssize_t threads = PyList_Size(cds_object);
  std::vector<Data *> cds, pds;
  for (Py_ssize_t i = 0; i < threads; ++i)
  {
    Data * cd = unwrap<Data>(PyList_GetItem(cds_object, i));
    Data * pd = unwrap<Data>(PyList_GetItem(pds_object, i));
    if (!cd || !pd)
    {
      PyErr_SetString(PyExc_TypeError, "advance takes two lists of pinocchio Data of one length (one per thread)");
      return nullptr;
    }
    cds.push_back(cd);
    pds.push_back(pd);
  }
  const Py_ssize_t nv = pm->nv;
  if (pm->nq != pm->nv || cm->nq != pm->nq || cm->nv != pm->nv)
  {
    PyErr_Format(
      PyExc_ValueError, "advance needs nq == nv on both models (got controller %d/%d, plant %d/%d)", cm->nq,
      cm->nv, pm->nq, pm->nv);
    return nullptr;
  }
  if (!(std::isfinite(dt) && dt > 0.0) || substeps < 1 || !std::isfinite(t0))
  {
    char message[200];  // PyErr_Format has no %g
    std::snprintf(
      message, sizeof message,
      "advance needs finite dt > 0 [s], finite t0 [s] and substeps >= 1 (got dt=%g, t0=%g, substeps=%ld)", dt,
      t0, substeps);
    PyErr_SetString(PyExc_ValueError, message);
    return nullptr;
  }
  Py_buffer probe;
  if (PyObject_GetBuffer(q_object, &probe, PyBUF_ND) != 0)
  {
    PyErr_Clear();
    PyErr_SetString(PyExc_TypeError, "q must be a writable contiguous float64 array");
    return nullptr;
  }
  const Py_ssize_t n = probe.ndim == 2 ? probe.shape[0] : -1;
  PyBuffer_Release(&probe);
  if (n < 1)
  {
    PyErr_Format(PyExc_ValueError, "q must be a float64 array of shape (N, %zd)", nv);
    return nullptr;
  }
  Buffer q("q", q_object, "float64", n, nv, true), v("v", v_object, "float64", n, nv, true),
    u("u", u_object, "float64", n, nv, false), tau("tau", tau_object, "float64", n, nv, false);
  if (!(q.ok() && v.ok() && u.ok() && tau.ok()))
    return nullptr;
  std::unique_ptr<Buffer> active;
  if (active_object != Py_None)
  {
    active.reset(new Buffer("active", active_object, "uint8", n, -1, false));
    if (!active->ok())
      return nullptr;
  }
  Stops stops{};
  std::vector<std::unique_ptr<Buffer>> held;
  if (stops_object != Py_None)
  {
    const Spec specs[10] = {{"stops lower", "float64", nv, -1, false}, {"stops upper", "float64", nv, -1, false},
                            {"stops enforced", "uint8", n, -1, false},  {"stops restitution", "float64", n, -1, false},
                            {"stops first_time", "float64", n, nv, true}, {"stops side", "int64", n, nv, true},
                            {"stops worst_excess", "float64", n, nv, true}, {"stops steps", "int64", n, nv, true},
                            {"stops impact_speed", "float64", n, nv, true}, {"stops energy", "float64", n, -1, true}};
    if (!hold_tuple(stops_object, "stops must be a tuple of the 10 arrays of JointStops (see the docstring)", specs,
                    10, held))
      return nullptr;
    stops = Stops{held[0]->data<double>(), held[1]->data<double>(), held[2]->data<uint8_t>(),
                  held[3]->data<double>(), held[4]->data<double>(), held[5]->data<int64_t>(),
                  held[6]->data<double>(), held[7]->data<int64_t>(), held[8]->data<double>(),
                  held[9]->data<double>()};
  }
  Saturation saturation{};
  if (saturation_object != Py_None)
  {
    const Spec specs[5] = {{"saturation limit", "float64", n, nv, false}, {"saturation steps", "int64", n, nv, true},
                           {"saturation worst_excess", "float64", n, nv, true},
                           {"saturation first_time", "float64", n, -1, true},
                           {"saturation first_joint", "int64", n, -1, true}};
    const size_t start = held.size();
    if (!hold_tuple(
          saturation_object, "saturation must be a tuple of the 5 arrays of Saturation (see the docstring)", specs,
          5, held))
      return nullptr;
    saturation = Saturation{held[start]->data<double>(), held[start + 1]->data<int64_t>(),
                            held[start + 2]->data<double>(), held[start + 3]->data<double>(),
                            held[start + 4]->data<int64_t>()};
  }
  Period period{cm, pm, q.data<double>(), v.data<double>(), active ? active->data<uint8_t>() : nullptr, n, nv,
                dt, substeps, hold != 0, stops_object != Py_None ? &stops : nullptr, {}};
  if (saturation_object != Py_None)
    period.hooks.push_back(Hook{&saturation, nullptr});
  const double * u_rows = u.data<double>();
  const double * tau_rows = tau.data<double>();
  const Py_ssize_t workers = std::min<Py_ssize_t>(threads, n);
  std::vector<std::string> errors(workers);
  Py_BEGIN_ALLOW_THREADS;
  auto work = [&](Py_ssize_t w) {
    try
    {
      run_columns(period, t0, u_rows, tau_rows, *cds[w], *pds[w], n * w / workers, n * (w + 1) / workers);
    }
    catch (const std::exception & exc)
    {
      errors[w] = exc.what();
      if (errors[w].empty())
        errors[w] = "unknown Pinocchio error";
    }
  };
  if (workers == 1)
    work(0);
  else
  {
    std::vector<std::thread> pool;
    for (Py_ssize_t w = 1; w < workers; ++w)
      pool.emplace_back(work, w);
    work(0);
    for (auto & thread : pool)
      thread.join();
  }
  Py_END_ALLOW_THREADS;
  for (const auto & error : errors)
    if (!error.empty())
    {
      PyErr_SetString(PyExc_RuntimeError, error.c_str());
      return nullptr;
    }
  Py_RETURN_NONE;
}

PyMethodDef METHODS[] = {
  {"advance", advance, METH_VARARGS, ADVANCE_DOC}, {nullptr, nullptr, 0, nullptr}};

PyModuleDef MODULE = {
  PyModuleDef_HEAD_INIT, "_advance",
  "The compiled physics steps of one control period for N columns (see armlaws.sim.compiled).", -1, METHODS};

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
