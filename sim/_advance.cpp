// armlaws.sim._advance: the physics steps of one control period, for N columns, in one call.
//
// The written-out stepper of armlaws.sim.stepping (``_inline``) in compiled code. For each active
// column (a row of the (N, nv) state) and each of the period's physics steps: eq. (10) by RNEA on
// the controller's model, a = (u - v) - q (after the first step, whose torque the loop computed
// at the sample; never, with ``hold``: linearize_at = "control" holds that torque), the plant's
// torque hooks that have a compiled form in its order (the actuation delay without jitter, the
// torque disturbances, the clip at the effort limits, the joints' DC motors: each the written-out
// twin of its Python hook, as RNEA, ABA and the stops are of theirs), the plant by
// ABA on the plant's model (WORLD convention, as armlaws.sim.plant.ABA_CONVENTION), semi-implicit
// Euler v = v + dt a, q = q + dt v (nq == nv), then the joint stops of armlaws.sim.joint_stops:
// a joint past a limit is recorded (warn) or put at its stop, its speed into it removed by the
// impulse dv = M^-1 e_J lambda (enforce; computed from M), with the same records.
//
// Bit for bit the Python stepper's, by construction: RNEA, ABA and CRBA are Pinocchio's own
// algorithms (RNEA and ABA compiled here from its headers with every call inlined, ``rnea`` and
// ``aba`` below; CRBA, for the stops' impulse, from its headers too), and every other operation
// is the Python stepper's in the same order with IEEE-754 double rounding: setup.py builds this
// file with -ffp-contract=off, so no multiply and add are fused (numpy never fuses them either),
// and the impulse's small solve is the Gaussian elimination written out in
// armlaws.sim.joint_stops._solve. No BLAS is called.
//
// Columns run on ``len(control_datas)`` threads (std::thread, one Data pair and one block of
// columns each), the GIL released. The extension is optional: armlaws.sim.compiled loads it when it was built against
// the Pinocchio that is running, and the loop falls back to the Python stepper otherwise.

#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <boost/python.hpp>
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/multibody.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <exception>
#include <limits>
#include <stdexcept>
#include <memory>
#include <string>
#include <thread>
#include <vector>

namespace {

namespace bp = boost::python;

// [column-samples] between two looks at pending signals in ``samples`` (its comment there)
constexpr Py_ssize_t SIGNAL_BLOCK = 4096;
using Model = pinocchio::Model;
using Data = pinocchio::Data;
using Vector = Eigen::VectorXd;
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

// JointStops._solve: A^-1 b by Gaussian elimination without pivoting, then back substitution;
// a (n * n, row-major) and b (n) are overwritten, the solution written into w (n).
void solve(double * a, double * b, size_t n, double * w)
{
  for (size_t p = 0; p < n; ++p)
    for (size_t r = p + 1; r < n; ++r)
    {
      const double f = a[r * n + p] / a[p * n + p];
      for (size_t k = p; k < n; ++k)
        a[r * n + k] = a[r * n + k] - f * a[p * n + k];
      b[r] = b[r] - f * b[p];
    }
  for (size_t r = n; r-- > 0;)
  {
    double sum = b[r];
    for (size_t k = r + 1; k < n; ++k)
      sum = sum - a[r * n + k] * w[k];
    w[r] = sum / a[r * n + r];
  }
}

// The stops' scratch, one per thread (``apply_stops`` looks it up at a stop step only): no
// allocation at a stop step once it has grown.
struct StopScratch
{
  std::vector<int> J, into, F;
  std::vector<double> a, b, X, vJ;
};

// JointStops._apply_column: column c's joints past a limit after a step ending at time t.
void apply_stops(
  const Stops & s, const Model & model, Data & data, Py_ssize_t nv, Py_ssize_t c, double t, double * q, double * v)
{
  bool past = false;
  for (Py_ssize_t j = 0; j < nv && !past; ++j)
    past = q[j] > s.upper[j] || q[j] < s.lower[j];
  if (!past)
    return;
  thread_local StopScratch w;
  std::vector<int> &J = w.J, &into = w.into, &F = w.F;
  std::vector<double> &a = w.a, &b = w.b, &X = w.X, &vJ = w.vJ;
  J.clear();
  for (Py_ssize_t j = 0; j < nv; ++j)
    if (q[j] > s.upper[j] || q[j] < s.lower[j])
      J.push_back(static_cast<int>(j));
  if (!s.enforced[c])
  {
    record(s, nv, c, t, q, J);
    return;
  }
  into.clear();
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
  // JointStops._impulse: M by CRBA (LOCAL, its upper triangle), the free joints F's velocities by
  // X = M_FF^-1 M_FJ, the energy by the Schur complement S = M_JJ - M_JF X
  pinocchio::crba(model, data, Map(q, nv), pinocchio::Convention::LOCAL);
  const auto & upper_m = data.M;
  auto M = [&](Py_ssize_t i, Py_ssize_t j) { return i <= j ? upper_m(i, j) : upper_m(j, i); };
  const double e = s.restitution[c];
  F.clear();
  for (Py_ssize_t i = 0, k = 0; i < nv; ++i)
  {
    if (k < static_cast<Py_ssize_t>(into.size()) && into[k] == i)
      ++k;
    else
      F.push_back(static_cast<int>(i));
  }
  const size_t nf = F.size(), m = into.size();
  a.resize(nf * nf);
  b.resize(nf);
  X.resize(m * nf);
  vJ.resize(m);
  for (size_t k = 0; k < m; ++k)
  {
    const int j = into[k];
    vJ[k] = v[j];
    double & impact = s.impact[c * nv + j];
    impact = std::max(impact, std::fabs(v[j]));
  }
  for (size_t k = 0; k < m; ++k)
  {
    for (size_t r = 0; r < nf; ++r)
    {
      for (size_t col = 0; col < nf; ++col)
        a[r * nf + col] = M(F[r], F[col]);
      b[r] = M(F[r], into[k]);
    }
    solve(a.data(), b.data(), nf, X.data() + k * nf);
  }
  double dot = 0.0;  // v_J^T S v_J
  for (size_t ia = 0; ia < m; ++ia)
  {
    double total = 0.0;
    for (size_t ib = 0; ib < m; ++ib)
    {
      double acc = 0.0;
      for (size_t f = 0; f < nf; ++f)
        acc = acc + M(into[ia], F[f]) * X[ib * nf + f];
      total = total + (M(into[ia], into[ib]) - acc) * vJ[ib];
    }
    dot = dot + vJ[ia] * total;
  }
  s.energy[c] = s.energy[c] + 0.5 * (1.0 - e * e) * dot;
  for (size_t f = 0; f < nf; ++f)
  {
    double acc = 0.0;
    for (size_t ib = 0; ib < m; ++ib)
      acc = acc + X[ib * nf + f] * vJ[ib];
    v[F[f]] = v[F[f]] + (1.0 + e) * acc;
  }
  for (size_t k = 0; k < m; ++k)
    v[into[k]] = 0.0 - e * vJ[k];  // (0.0 -: no -0.0 at e = 0)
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

// The actuation delay (armlaws.sim.sensing.actuation_delay.ActuationDelay, stacked, no column with
// jitter), ActuationDelay._keep and ActuationDelay.torque written out per column (stacked, column c
// receives what a hook of its own gives: ActuationDelay.stack). A column keeps the commands made, in
// the order made, with the time each is due: the rows before ``end`` of its buffers (``kept`` rows
// at first; when full, the rows from the one it receives on moved down, into buffers twice as large
// when they fill half of them), the row after them due never (inf).
struct DelayColumn
{
  std::vector<double> due;  // (rows,) [s]
  std::vector<double> commands;  // (rows, nv): the torque [N m] (or the drives' command) made
  Py_ssize_t end = 0, at = 0;  // the rows kept; the row of the command the column receives
};

struct Delay
{
  const double * delay;  // (N,) [s]
  double tolerance;  // [s] TIME_TOLERANCE: times closer than this count as equal
  Py_ssize_t kept;  // [commands] KEPT_ROWS, the buffers' first size (>= 2)
  DelayColumn * columns;  // (N,): the state, kept between calls (``delay_state``)
};

// ActuationDelay._keep on one column: the command tau (nv,) appended, due at ``due`` [s].
void keep(DelayColumn & d, Py_ssize_t nv, Py_ssize_t kept, double due, const double * tau)
{
  const Py_ssize_t rows = static_cast<Py_ssize_t>(d.due.size());
  if (rows == 0)
  {
    d.due.resize(kept);
    d.commands.resize(kept * nv);
  }
  else if (d.end + 1 == rows)  // full: the rows the column can still receive to the bottom
  {
    const Py_ssize_t start = d.at, live = d.end - start;
    if (start > 0)  // (older rows are no longer received)
    {
      std::copy(d.due.begin() + start, d.due.begin() + d.end, d.due.begin());
      std::copy(d.commands.begin() + start * nv, d.commands.begin() + d.end * nv, d.commands.begin());
    }
    if (live >= rows / 2)  // in buffers twice as large when they fill half of these
    {
      d.due.resize(2 * rows);
      d.commands.resize(2 * rows * nv);
    }
    d.at -= start;
    d.end = live;
  }
  d.due[d.end] = due;
  std::copy(tau, tau + nv, d.commands.begin() + d.end * nv);
  d.end += 1;
  d.due[d.end] = std::numeric_limits<double>::infinity();
}

// ActuationDelay.torque on column c at time t [s]: tau kept, due at t + delay; then the newest
// command due at t (up to the tolerance) into out: without jitter commands fall due in the order
// made, so the column's row steps on while the next one is due (the first command until one is).
void delay_column(const Delay & s, Py_ssize_t nv, Py_ssize_t c, double t, const double * tau, double * out)
{
  DelayColumn & d = s.columns[c];
  keep(d, nv, s.kept, t + s.delay[c], tau);
  const double now = t + s.tolerance;
  while (d.due[d.at + 1] <= now)
    d.at += 1;
  const double * command = d.commands.data() + d.at * nv;
  std::copy(command, command + nv, out);
}

// The joints' geared DC motors (armlaws.sim.actuators.dc_motor.DCMotors, stacked): their
// parameters and records are (nv, N) arrays, joint j of column c at j N + c.
struct Motors
{
  const double *gain, *resistance, *back_emf, *ratio, *voltage, *current_limit;  // N eta k_t [N m/A], R [ohm],
                                                                               // k_e [V s/rad], N, V_max [V], I_max [A]
  int64_t * steps;  // physics steps at the envelope
  double *peak_voltage, *peak_current, *peak_delivered;  // [V], [A], [N m]
  double * first;  // (2, N): the first time at the envelope [s] (NaN: none yet), and its joint
};

// np.maximum and np.minimum of two numbers: a NaN is kept; of two equal ones (0.0 and -0.0), the
// second, as numpy's loops return them.
double maximum(double a, double b)
{
  return std::isnan(a) ? a : std::isnan(b) ? b : (a > b ? a : b);
}

double minimum(double a, double b)
{
  return std::isnan(a) ? a : std::isnan(b) ? b : (a < b ? a : b);
}

// DCMotors.limited on column c: tau clipped into the motors' envelope at joint speeds v
// (DCMotors.envelope: w = N v, the current within the supply's and the drive's limits), into out.
void envelope(const Motors & m, Py_ssize_t n, Py_ssize_t nv, Py_ssize_t c, const double * v, const double * tau,
              double * out)
{
  for (Py_ssize_t j = 0; j < nv; ++j)
  {
    const Py_ssize_t k = j * n + c;
    const double w = m.ratio[k] * v[j];
    const double i_hi = minimum((m.voltage[k] - m.back_emf[k] * w) / m.resistance[k], m.current_limit[k]);
    const double i_lo = maximum((-m.voltage[k] - m.back_emf[k] * w) / m.resistance[k], -m.current_limit[k]);
    out[j] = minimum(maximum(tau[j], m.gain[k] * i_lo), m.gain[k] * i_hi);
  }
}

// DCMotors.torque on column c at time t [s] and joint speeds v: the voltage and current the
// commanded tau needs (V = R i + k_e N v, i = tau / (N eta k_t)) into their peaks, tau clipped
// into the envelope (into out), the steps at it and the first one recorded, the peak delivered.
void drive(const Motors & m, Py_ssize_t n, Py_ssize_t nv, Py_ssize_t c, double t, const double * v, const double * tau,
           double * out)
{
  for (Py_ssize_t j = 0; j < nv; ++j)
  {
    const Py_ssize_t k = j * n + c;
    const double current = tau[j] / m.gain[k];
    const double volts = m.resistance[k] * current + m.back_emf[k] * m.ratio[k] * v[j];
    m.peak_voltage[k] = maximum(m.peak_voltage[k], std::fabs(volts));
    m.peak_current[k] = maximum(m.peak_current[k], std::fabs(current));
  }
  envelope(m, n, nv, c, v, tau, out);
  for (Py_ssize_t j = 0; j < nv; ++j)
  {
    const Py_ssize_t k = j * n + c;
    if (!(out[j] == tau[j]))
    {
      m.steps[k] += 1;
      if (std::isnan(m.first[c]))
      {
        m.first[c] = t;
        m.first[n + c] = static_cast<double>(j);
      }
    }
    m.peak_delivered[k] = maximum(m.peak_delivered[k], std::fabs(out[j]));
  }
}

// eq. (10)'s RNEA and the plant's ABA (WORLD convention) on column arrays of nv: Pinocchio's
// algorithms compiled here from its headers (RNEA as impl::rnea on Eigen::Map arguments, which
// libpinocchio does not instantiate), every call inside them inlined (flatten: its small
// spatial-algebra functions were out-of-line calls); the same operations in the same order as
// the library's, inlining changes no rounding (tests/sim/test_compiled_step.py: the Python
// stepper's pinocchio.rnea and pinocchio.aba, bit for bit).
using Column = Eigen::Map<const Vector>;

__attribute__((flatten)) const Vector & rnea(const Model & model, Data & data, const double * q, const double * v,
                                             const double * a, Py_ssize_t nv)
{
  return pinocchio::impl::rnea(model, data, Column(q, nv), Column(v, nv), Column(a, nv));
}

__attribute__((flatten)) const Vector & aba(const Model & model, Data & data, const double * q, const double * v,
                                            const double * tau, Py_ssize_t nv)
{
  return pinocchio::aba(model, data, Column(q, nv), Column(v, nv), Column(tau, nv), pinocchio::Convention::WORLD);
}

// One torque hook of the plant, in the order the plant applies them: one of the four set.
struct Hook
{
  const Saturation * saturation = nullptr;
  const Disturbance * disturbance = nullptr;
  const Delay * delay = nullptr;
  const Motors * motors = nullptr;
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
  for (long i = 0; i < p.substeps; ++i)
  {
    const bool recompute = i && !p.hold;
    if (recompute)
    {
      for (Py_ssize_t j = 0; j < nv; ++j)
        a_des[j] = (u[j] - v[j]) - q[j];  // eq. (10): a = u_c - v - q
      rnea(*p.cm, cd, q, v, a_des.data(), nv);
    }
    const double t = t0 + static_cast<double>(i) * p.dt;
    const double * torque = recompute ? cd.tau.data() : tau0;
    int next = 0;
    for (const Hook & hook : p.hooks)  // each hook takes the torque the one before it gave
    {
      double * out = work[next].data();
      if (hook.saturation)
        saturate(*hook.saturation, nv, c, t, torque, out);
      else if (hook.disturbance)
        disturb(*hook.disturbance, p.n, nv, c, t, torque, out);
      else if (hook.delay)
        delay_column(*hook.delay, nv, c, t, torque, out);
      else
        drive(*hook.motors, p.n, nv, c, t, v, torque, out);
      torque = out;
      next = 1 - next;
    }
    aba(*p.pm, pd, q, v, torque, nv);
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
  "        hold=False, active=None, stops=None, hooks=None) -> None\n"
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
  "hooks: a tuple of the plant's torque hooks in its order, as ``samples`` takes them (each\n"
  "hook's compiled_hook(): the saturation, the disturbances, the actuation delay, the DC motors),\n"
  "applied at every step and their records updated in place. dt [s] > 0, substeps >= 1.";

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

// The controller's and the plant's Model and one Data of each per thread, or false with the
// Python error set.
bool models_and_datas(const char * function, PyObject * cm_object, PyObject * cds_object, PyObject * pm_object,
                      PyObject * pds_object, Model *& cm, Model *& pm, std::vector<Data *> & cds,
                      std::vector<Data *> & pds)
{
  cm = unwrap<Model>(cm_object);
  pm = unwrap<Model>(pm_object);
  if (!cm || !pm)
  {
    PyErr_Format(PyExc_TypeError, "%s takes a pinocchio Model for the controller, then for the plant", function);
    return false;
  }
  const bool lists = PyList_Check(cds_object) && PyList_Check(pds_object) && PyList_Size(cds_object) >= 1
                     && PyList_Size(cds_object) == PyList_Size(pds_object);
  for (Py_ssize_t i = 0; lists && i < PyList_Size(cds_object); ++i)
  {
    cds.push_back(unwrap<Data>(PyList_GetItem(cds_object, i)));
    pds.push_back(unwrap<Data>(PyList_GetItem(pds_object, i)));
    if (!cds.back() || !pds.back())
      break;
  }
  if (!lists || cds.empty() || !cds.back() || !pds.back() || cds.size() != static_cast<size_t>(PyList_Size(cds_object)))
  {
    PyErr_Format(PyExc_TypeError, "%s takes two lists of pinocchio Data of one length (one per thread)", function);
    return false;
  }
  if (pm->nq != pm->nv || cm->nq != pm->nq || cm->nv != pm->nv)
  {
    PyErr_Format(
      PyExc_ValueError, "%s needs nq == nv on both models (got controller %d/%d, plant %d/%d)", function, cm->nq,
      cm->nv, pm->nq, pm->nv);
    return false;
  }
  return true;
}

// The number of rows N of the state q (N, nv), or -1 with the Python error set.
// The length of the first dimension of ``object``'s buffer when it has ``ndim`` dimensions, else -1
// (no error set): the size the arrays' checks (Buffer) are then made against.
Py_ssize_t leading_length(PyObject * object, int ndim)
{
  Py_buffer probe;
  if (PyObject_GetBuffer(object, &probe, PyBUF_ND) != 0)
  {
    PyErr_Clear();
    return -1;
  }
  const Py_ssize_t n = probe.ndim == ndim ? probe.shape[0] : -1;
  PyBuffer_Release(&probe);
  return n;
}

Py_ssize_t columns_of(PyObject * q_object, Py_ssize_t nv)
{
  Py_buffer probe;
  if (PyObject_GetBuffer(q_object, &probe, PyBUF_ND) != 0)
  {
    PyErr_Clear();
    PyErr_SetString(PyExc_TypeError, "q must be a writable contiguous float64 array");
    return -1;
  }
  const Py_ssize_t n = probe.ndim == 2 ? probe.shape[0] : -1;
  PyBuffer_Release(&probe);
  if (n < 1)
    PyErr_Format(PyExc_ValueError, "q must be a float64 array of shape (N, %zd)", nv);
  return n;
}

bool check_step(const char * function, double dt, long substeps)
{
  if (std::isfinite(dt) && dt > 0.0 && substeps >= 1)
    return true;
  char message[200];  // PyErr_Format has no %g
  std::snprintf(message, sizeof message, "%s needs finite dt > 0 [s] and substeps >= 1 (got dt=%g, substeps=%ld)",
                function, dt, substeps);
  PyErr_SetString(PyExc_ValueError, message);
  return false;
}

// The stops argument (the 10 arrays of JointStops) into ``stops``; false with the error set.
bool parse_stops(PyObject * object, Py_ssize_t n, Py_ssize_t nv, std::vector<std::unique_ptr<Buffer>> & held,
                 Stops & stops)
{
  const Spec specs[10] = {{"stops lower", "float64", nv, -1, false}, {"stops upper", "float64", nv, -1, false},
                          {"stops enforced", "uint8", n, -1, false},  {"stops restitution", "float64", n, -1, false},
                          {"stops first_time", "float64", n, nv, true}, {"stops side", "int64", n, nv, true},
                          {"stops worst_excess", "float64", n, nv, true}, {"stops steps", "int64", n, nv, true},
                          {"stops impact_speed", "float64", n, nv, true}, {"stops energy", "float64", n, -1, true}};
  const size_t s = held.size();
  if (!hold_tuple(object, "stops must be a tuple of the 10 arrays of JointStops (see the docstring)", specs, 10, held))
    return false;
  stops = Stops{held[s]->data<double>(),     held[s + 1]->data<double>(), held[s + 2]->data<uint8_t>(),
                held[s + 3]->data<double>(), held[s + 4]->data<double>(), held[s + 5]->data<int64_t>(),
                held[s + 6]->data<double>(), held[s + 7]->data<int64_t>(), held[s + 8]->data<double>(),
                held[s + 9]->data<double>()};
  return true;
}

// The saturation's 5 arrays (limit, steps, worst_excess, first_time, first_joint).
bool parse_saturation(PyObject * object, Py_ssize_t n, Py_ssize_t nv, std::vector<std::unique_ptr<Buffer>> & held,
                      Saturation & saturation)
{
  const Spec specs[5] = {{"saturation limit", "float64", n, nv, false}, {"saturation steps", "int64", n, nv, true},
                         {"saturation worst_excess", "float64", n, nv, true},
                         {"saturation first_time", "float64", n, -1, true},
                         {"saturation first_joint", "int64", n, -1, true}};
  const size_t s = held.size();
  if (!hold_tuple(object, "saturation must be a tuple of the 5 arrays of Saturation (see the docstring)", specs, 5,
                  held))
    return false;
  saturation = Saturation{held[s]->data<double>(), held[s + 1]->data<int64_t>(), held[s + 2]->data<double>(),
                          held[s + 3]->data<double>(), held[s + 4]->data<int64_t>()};
  return true;
}

// The disturbances' arrays (slots S, width L, then kind int64 (S N), start, end, magnitude, dts
// (S N), joints (S N nv), table (S N L), table_length int64 (S), every one flat).
bool parse_disturbance(PyObject * object, Py_ssize_t n, Py_ssize_t nv, std::vector<std::unique_ptr<Buffer>> & held,
                       Disturbance & d)
{
  const char * message = "disturbances must be a tuple (slots, width, kind, start, end, magnitude, dts, joints, "
                         "table, table_length) (see the docstring)";
  if (!PyTuple_Check(object) || PyTuple_Size(object) != 10)
  {
    PyErr_SetString(PyExc_TypeError, message);
    return false;
  }
  const Py_ssize_t slots = PyLong_AsSsize_t(PyTuple_GetItem(object, 0));
  const Py_ssize_t width = PyLong_AsSsize_t(PyTuple_GetItem(object, 1));
  if (PyErr_Occurred() || slots < 0 || width < 0)
  {
    PyErr_Clear();
    PyErr_SetString(PyExc_TypeError, message);
    return false;
  }
  const Py_ssize_t sn = slots * n;
  const Spec specs[8] = {{"disturbances kind", "int64", sn, -1, false},
                         {"disturbances start", "float64", sn, -1, false},
                         {"disturbances end", "float64", sn, -1, false},
                         {"disturbances magnitude", "float64", sn, -1, false},
                         {"disturbances dts", "float64", sn, -1, false},
                         {"disturbances joints", "float64", sn * nv, -1, false},
                         {"disturbances table", "float64", sn * width, -1, false},
                         {"disturbances table_length", "int64", slots, -1, false}};
  const size_t s = held.size();
  for (Py_ssize_t i = 0; i < 8; ++i)
  {
    held.emplace_back(new Buffer(specs[i].name, PyTuple_GetItem(object, i + 2), specs[i].kind, specs[i].rows,
                                 specs[i].cols, specs[i].writable));
    if (!held.back()->ok())
      return false;
  }
  d = Disturbance{slots,
                  width,
                  held[s]->data<int64_t>(),
                  held[s + 1]->data<double>(),
                  held[s + 2]->data<double>(),
                  held[s + 3]->data<double>(),
                  held[s + 4]->data<double>(),
                  held[s + 5]->data<double>(),
                  held[s + 6]->data<double>(),
                  held[s + 7]->data<int64_t>()};
  for (Py_ssize_t i = 0; i < slots; ++i)
    if (d.table_length[i] < 0 || d.table_length[i] > width)
    {
      PyErr_SetString(PyExc_ValueError, "disturbances table_length must lie in [0, width]");
      return false;
    }
  return true;
}

const char DELAY_STATE[] = "armlaws.sim._advance.delay_state";

void free_delay_state(PyObject * capsule)
{
  delete static_cast<std::vector<DelayColumn> *>(PyCapsule_GetPointer(capsule, DELAY_STATE));
}

// The delay's (delays (N,), tolerance [s], kept, state) into ``delay``; false with the error set.
bool parse_delay(PyObject * object, Py_ssize_t n, std::vector<std::unique_ptr<Buffer>> & held, Delay & delay)
{
  const double tolerance = PyFloat_AsDouble(PyTuple_GetItem(object, 1));
  const Py_ssize_t kept = PyLong_AsSsize_t(PyTuple_GetItem(object, 2));
  PyObject * state = PyTuple_GetItem(object, 3);
  auto * columns = PyCapsule_IsValid(state, DELAY_STATE)
                     ? static_cast<std::vector<DelayColumn> *>(PyCapsule_GetPointer(state, DELAY_STATE))
                     : nullptr;
  if (PyErr_Occurred() || !(tolerance >= 0.0) || kept < 2 || !columns
      || static_cast<Py_ssize_t>(columns->size()) != n)
  {
    PyErr_Clear();
    PyErr_SetString(PyExc_TypeError, "the delay must be (2, delays (N,), tolerance [s] >= 0, kept rows >= 2, "
                                     "a delay_state of N columns)");
    return false;
  }
  held.emplace_back(new Buffer("delay delays", PyTuple_GetItem(object, 0), "float64", n, -1, false));
  if (!held.back()->ok())
    return false;
  delay = Delay{held.back()->data<double>(), tolerance, kept, columns->data()};
  return true;
}

// The motors' 11 arrays (gain, resistance, back_emf, ratio, voltage, current_limit, steps,
// peak_voltage, peak_current, peak_delivered, each (nv, N), and first (2, N)).
bool parse_motors(PyObject * object, Py_ssize_t n, Py_ssize_t nv, std::vector<std::unique_ptr<Buffer>> & held,
                  Motors & motors)
{
  const Spec specs[11] = {{"motors gain", "float64", nv, n, false}, {"motors resistance", "float64", nv, n, false},
                          {"motors back_emf", "float64", nv, n, false}, {"motors ratio", "float64", nv, n, false},
                          {"motors voltage", "float64", nv, n, false},
                          {"motors current_limit", "float64", nv, n, false}, {"motors steps", "int64", nv, n, true},
                          {"motors peak_voltage", "float64", nv, n, true},
                          {"motors peak_current", "float64", nv, n, true},
                          {"motors peak_delivered", "float64", nv, n, true}, {"motors first", "float64", 2, n, true}};
  const size_t s = held.size();
  if (!hold_tuple(object, "motors must be a tuple of the 11 arrays of DCMotors (see the docstring)", specs, 11, held))
    return false;
  motors = Motors{held[s]->data<double>(),      held[s + 1]->data<double>(), held[s + 2]->data<double>(),
                  held[s + 3]->data<double>(),  held[s + 4]->data<double>(), held[s + 5]->data<double>(),
                  held[s + 6]->data<int64_t>(), held[s + 7]->data<double>(), held[s + 8]->data<double>(),
                  held[s + 9]->data<double>(),  held[s + 10]->data<double>()};
  return true;
}

// The compiled torque hooks of a call, their arrays held for it.
struct Hooks
{
  std::vector<Saturation> saturations;
  std::vector<Disturbance> disturbances;
  std::vector<Delay> delays;
  std::vector<Motors> motors;
};

// The ``hooks`` argument (a tuple of (code, arrays...)) appended to ``out`` in its order; false
// with the error set.
bool parse_hooks(PyObject * hooks_object, Py_ssize_t n, Py_ssize_t nv, std::vector<std::unique_ptr<Buffer>> & held,
                 Hooks & store, std::vector<Hook> & out)
{
  if (!PyTuple_Check(hooks_object))
  {
    PyErr_SetString(PyExc_TypeError, "hooks must be a tuple of torque hooks (see the docstring)");
    return false;
  }
  const Py_ssize_t hook_count = PyTuple_Size(hooks_object);
  store.saturations.resize(hook_count);  // sized once: the hooks point into them
  store.disturbances.resize(hook_count);
  store.delays.resize(hook_count);
  store.motors.resize(hook_count);
  for (Py_ssize_t i = 0; i < hook_count; ++i)
  {
    PyObject * hook = PyTuple_GetItem(hooks_object, i);
    const long code = PyTuple_Check(hook) && PyTuple_Size(hook) >= 1 ? PyLong_AsLong(PyTuple_GetItem(hook, 0)) : -1;
    if (PyErr_Occurred())
      PyErr_Clear();
    const Py_ssize_t size = code >= 0 ? PyTuple_Size(hook) : 0;
    if ((code == 0 && size == 6) || (code == 1 && size == 11) || (code == 2 && size == 5) || (code == 3 && size == 12))
    {
      PyObject * arrays = PyTuple_GetSlice(hook, 1, size);
      Hook made;
      bool ok;
      if (code == 0)
      {
        ok = parse_saturation(arrays, n, nv, held, store.saturations[i]);
        made.saturation = &store.saturations[i];
      }
      else if (code == 1)
      {
        ok = parse_disturbance(arrays, n, nv, held, store.disturbances[i]);
        made.disturbance = &store.disturbances[i];
      }
      else if (code == 2)
      {
        ok = parse_delay(arrays, n, held, store.delays[i]);
        made.delay = &store.delays[i];
      }
      else
      {
        ok = parse_motors(arrays, n, nv, held, store.motors[i]);
        made.motors = &store.motors[i];
      }
      Py_DECREF(arrays);
      if (!ok)
        return false;
      out.push_back(made);
    }
    else
    {
      PyErr_Format(PyExc_TypeError,
                   "hooks[%zd] must be (0, saturation arrays), (1, disturbance arrays), (2, delay arrays) or "
                   "(3, motor arrays)", i);
      return false;
    }
  }
  return true;
}

PyObject * delay_state(PyObject *, PyObject * args)
{
  Py_ssize_t n;
  if (!PyArg_ParseTuple(args, "n:delay_state", &n))
    return nullptr;
  if (n < 1)
  {
    PyErr_Format(PyExc_ValueError, "delay_state needs columns >= 1 (got %zd)", n);
    return nullptr;
  }
  auto * state = new std::vector<DelayColumn>(static_cast<size_t>(n));
  PyObject * capsule = PyCapsule_New(state, DELAY_STATE, free_delay_state);
  if (!capsule)
    delete state;
  return capsule;
}

const char DELAY_STATE_DOC[] =
  "delay_state(columns) -> capsule\n"
  "\n"
  "A new, empty state of the compiled actuation delay for ``columns`` columns: each column's commands\n"
  "and due times (armlaws.sim.sensing.actuation_delay.ActuationDelay's buffers), kept between the\n"
  "calls that take it in a delay hook (2, delays, tolerance, kept, state).";

// fn(w) on ``workers`` threads (w = 0 on this one), the GIL released; the first error, or empty.
template <class Fn>
std::string on_threads(Py_ssize_t workers, Fn fn)
{
  std::vector<std::string> errors(workers);
  auto work = [&](Py_ssize_t w) {
    try
    {
      fn(w);
    }
    catch (const std::exception & exc)
    {
      errors[w] = exc.what();
      if (errors[w].empty())
        errors[w] = "unknown Pinocchio error";
    }
  };
  Py_BEGIN_ALLOW_THREADS;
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
      return error;
  return {};
}

PyObject * advance(PyObject *, PyObject * args)
{
  PyObject *cm_object, *cds_object, *pm_object, *pds_object;
  PyObject *q_object, *v_object, *u_object, *tau_object;
  PyObject *active_object = Py_None, *stops_object = Py_None, *hooks_object = Py_None;
  double dt, t0;
  long substeps;
  int hold = 0;
  if (!PyArg_ParseTuple(
        args, "OOOOOOOOdld|pOOO:advance", &cm_object, &cds_object, &pm_object, &pds_object, &q_object,
        &v_object, &u_object, &tau_object, &dt, &substeps, &t0, &hold, &active_object, &stops_object,
        &hooks_object))
    return nullptr;
  Model *cm, *pm;
  std::vector<Data *> cds, pds;
  if (!models_and_datas("advance", cm_object, cds_object, pm_object, pds_object, cm, pm, cds, pds))
    return nullptr;
  const Py_ssize_t nv = pm->nv;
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
  const Py_ssize_t n = columns_of(q_object, nv);
  if (n < 1)
    return nullptr;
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
  std::vector<std::unique_ptr<Buffer>> held;
  Stops stops{};
  if (stops_object != Py_None && !parse_stops(stops_object, n, nv, held, stops))
    return nullptr;
  Period period{cm, pm, q.data<double>(), v.data<double>(), active ? active->data<uint8_t>() : nullptr, n, nv,
                dt, substeps, hold != 0, stops_object != Py_None ? &stops : nullptr, {}};
  Hooks store;
  if (hooks_object != Py_None && !parse_hooks(hooks_object, n, nv, held, store, period.hooks))
    return nullptr;
  const double * u_rows = u.data<double>();
  const double * tau_rows = tau.data<double>();
  const Py_ssize_t workers = std::min<Py_ssize_t>(static_cast<Py_ssize_t>(cds.size()), n);
  const std::string error = on_threads(workers, [&](Py_ssize_t w) {
    run_columns(period, t0, u_rows, tau_rows, *cds[w], *pds[w], n * w / workers, n * (w + 1) / workers);
  });
  if (!error.empty())
  {
    PyErr_SetString(PyExc_RuntimeError, error.c_str());
    return nullptr;
  }
  Py_RETURN_NONE;
}

// One law's realization (armlaws.ctrl.linear_law.LinearLaw.compiled_terms) over its G columns
// of the batch: its state x (G, nx, nv) and its terms, each (source, index, kind) and a
// coefficient per column and joint.
struct Law
{
  Py_ssize_t nx, outputs, updates, columns;  // columns: G
  double * x;  // (G, nx, nv)
  const int64_t * output_terms;  // (T, 3): source 0 the state, 1 the inputs w; index; kind 1 or 2
  const double * output_coefs;  // (T, G, nv)
  const int64_t * update_terms;  // (S, 3): source 0 the state, 1 the inputs, 2 the output u_c
  const double * update_coefs;  // (S, G, nx, nv)
};

// The measurement (armlaws.sim.sensing.encoder.Encoder, stacked): the noise drawn ahead (or none)
// added, then each column quantized to its quantum (0: not).
struct Sensing
{
  const double *q_noise, *v_noise;  // (samples, N, nv) or nullptr
  const double *q_quantum, *v_quantum;  // (N,)
};

struct Samples
{
  Period period;
  std::vector<Law> laws;
  std::vector<Py_ssize_t> law_of, slot_of;  // per column: its law, and its column within that law's
  const Sensing * sensing;
  double *log_q, *log_v, *log_tau, *log_u;  // (samples, N, nv)
  const double * ref;  // (samples, N, nv)
  const double * times;  // (samples,) [s]
  Py_ssize_t samples;
  double max_speed;  // [rad/s]
};

struct Scratch
{
  Vector qm, vm, a, tau, x, work[2];
  explicit Scratch(Py_ssize_t nv, Py_ssize_t nx)
    : qm(nv), vm(nv), a(nv), tau(nv), x(std::max<Py_ssize_t>(nx, 1) * nv), work{Vector(nv), Vector(nv)}
  {
  }
};

// The measured value of row (nv,) into out: the noise added (numpy's q + drawn[k]), then rounded to
// the nearest multiple of quantum (np.round: half to even); the row itself when neither applies.
const double * measured(const double * row, const double * noise, double quantum, Py_ssize_t nv, double * out)
{
  const double * x = row;
  if (noise)
  {
    for (Py_ssize_t j = 0; j < nv; ++j)
      out[j] = row[j] + noise[j];
    x = out;
  }
  if (quantum > 0.0)
  {
    for (Py_ssize_t j = 0; j < nv; ++j)
      out[j] = quantum * std::nearbyint(x[j] / quantum);
    x = out;
  }
  return x;
}

// Sample k of column c (simulate_columns' loop body): the log row of the state, the measurement,
// the law's update, eq. (10) at the sample, the log row of the torque (as delivered) and of u_c,
// then (but at the last sample) the period, for an active column. True when the column's speed
// then fails the loop's divergence test (a joint faster than max_speed, or not finite).
bool sample_column(const Samples & r, Data & cd, Data & pd, Py_ssize_t k, Py_ssize_t c, Scratch & s)
{
  const Period & p = r.period;
  const Law & law = r.laws[r.law_of[c]];
  const Py_ssize_t nv = p.nv, n = p.n, nx = law.nx, g = law.columns, slot = r.slot_of[c], row = (k * n + c) * nv;
  double * q = p.q + c * nv;
  double * v = p.v + c * nv;
  double * lq = r.log_q + row;
  double * lv = r.log_v + row;
  std::copy(q, q + nv, lq);
  std::copy(v, v + nv, lv);
  const double *qm = lq, *vm = lv;
  if (r.sensing)
  {
    const Sensing & m = *r.sensing;
    qm = measured(lq, m.q_noise ? m.q_noise + row : nullptr, m.q_quantum[c], nv, s.qm.data());
    vm = measured(lv, m.v_noise ? m.v_noise + row : nullptr, m.v_quantum[c], nv, s.vm.data());
  }
  // the law's update (LinearLaw.step): u_c = C x + D w, then x = A x + B w + E u_c, each element
  // a sum of the used terms in their order (the first one not added to zero; kind 1: no multiply)
  const double * w[3] = {r.ref + row, qm, vm};
  double * x = law.x + slot * nx * nv;
  double * u = r.log_u + row;
  for (Py_ssize_t j = 0; j < nv; ++j)
  {
    double sum = 0.0;
    for (Py_ssize_t t = 0; t < law.outputs; ++t)
    {
      const int64_t * term = law.output_terms + 3 * t;
      const double value = term[0] == 0 ? x[term[1] * nv + j] : w[term[1]][j];
      const double product = term[2] == 1 ? value : law.output_coefs[(t * g + slot) * nv + j] * value;
      sum = t == 0 ? product : sum + product;
    }
    u[j] = sum;
  }
  if (nx)
  {
    for (Py_ssize_t i = 0; i < nx; ++i)
      for (Py_ssize_t j = 0; j < nv; ++j)
      {
        double sum = 0.0;
        for (Py_ssize_t t = 0; t < law.updates; ++t)
        {
          const int64_t * term = law.update_terms + 3 * t;
          const double value = term[0] == 0 ? x[term[1] * nv + j] : term[0] == 1 ? w[term[1]][j] : u[j];
          const double product = term[2] == 1 ? value : law.update_coefs[((t * g + slot) * nx + i) * nv + j] * value;
          sum = t == 0 ? product : sum + product;
        }
        s.x[i * nv + j] = sum;
      }
    std::copy(s.x.data(), s.x.data() + nx * nv, x);
  }
  // eq. (10) at the sample, on the measured state: tau = rnea(q, v, (u_c - v) - q)
  for (Py_ssize_t j = 0; j < nv; ++j)
    s.a[j] = (u[j] - vm[j]) - qm[j];
  rnea(*p.cm, cd, qm, vm, s.a.data(), nv);
  s.tau = cd.tau;
  double * lt = r.log_tau + row;  // logged: the torque delivered (PlantColumns.delivered)
  std::copy(s.tau.data(), s.tau.data() + nv, lt);
  for (const Hook & hook : p.hooks)  // the limiting hooks, without records (PlantColumns.delivered)
    if (hook.saturation)
      clip(*hook.saturation, nv, c, lt, lt);
    else if (hook.motors)
      envelope(*hook.motors, n, nv, c, lv, lt, lt);
  if (k == r.samples - 1 || (p.active && !p.active[c]))
    return false;
  period_column(p, cd, pd, c, r.times[k], u, s.tau.data(), s.a, s.work);
  for (Py_ssize_t j = 0; j < nv; ++j)
    if (!(std::fabs(v[j]) <= r.max_speed))
      return true;
  return false;
}

// One law of the ``law`` argument, (x, nx, output_terms, output_coefs, update_terms,
// update_coefs, columns), into ``law``; its columns (int64 (G,)) are the last buffer held.
bool parse_law(PyObject * object, Py_ssize_t n, Py_ssize_t nv, std::vector<std::unique_ptr<Buffer>> & held, Law & law)
{
  if (!PyTuple_Check(object) || PyTuple_Size(object) != 7)
  {
    PyErr_SetString(PyExc_TypeError, "each law must be a tuple (x, nx, output_terms, output_coefs, update_terms, "
                                     "update_coefs, columns)");
    return false;
  }
  const Py_ssize_t nx = PyLong_AsSsize_t(PyTuple_GetItem(object, 1));
  if (PyErr_Occurred() || nx < 0)
  {
    PyErr_Clear();
    PyErr_SetString(PyExc_TypeError, "law's nx must be a whole number >= 0");
    return false;
  }
  Py_ssize_t lengths[3];  // the number of terms (the spec arrays' length / 3), and of columns
  for (int i = 0; i < 3; ++i)
  {
    Py_buffer probe;
    if (PyObject_GetBuffer(PyTuple_GetItem(object, i < 2 ? 2 + 2 * i : 6), &probe, PyBUF_ND) != 0)
    {
      PyErr_Clear();
      PyErr_SetString(PyExc_TypeError, "law's terms and columns must be int64 arrays");
      return false;
    }
    const Py_ssize_t size = probe.ndim == 1 ? probe.shape[0] : -1;
    PyBuffer_Release(&probe);
    lengths[i] = i == 2 ? size : (size >= 0 && size % 3 == 0 ? size / 3 : -1);
    if (lengths[i] < 0 || (i == 2 && (lengths[i] < 1 || lengths[i] > n)))
    {
      PyErr_SetString(PyExc_ValueError, "law's terms must be flat (T, 3) int64 arrays, its columns 1 to N of them");
      return false;
    }
  }
  const Py_ssize_t g = lengths[2];
  const Spec specs[6] = {{"law x", "float64", g * nx * nv, -1, true},
                         {"law output_terms", "int64", 3 * lengths[0], -1, false},
                         {"law output_coefs", "float64", lengths[0] * g * nv, -1, false},
                         {"law update_terms", "int64", 3 * lengths[1], -1, false},
                         {"law update_coefs", "float64", lengths[1] * g * nx * nv, -1, false},
                         {"law columns", "int64", g, -1, false}};
  const size_t l = held.size();
  for (int i = 0; i < 6; ++i)
  {
    held.emplace_back(new Buffer(specs[i].name, PyTuple_GetItem(object, i == 0 ? 0 : i + 1), specs[i].kind,
                                 specs[i].rows, -1, specs[i].writable));
    if (!held.back()->ok())
      return false;
  }
  law = Law{nx, lengths[0], lengths[1], g, held[l]->data<double>(), held[l + 1]->data<int64_t>(),
            held[l + 2]->data<double>(), held[l + 3]->data<int64_t>(), held[l + 4]->data<double>()};
  for (int i = 0; i < 2; ++i)  // every term names a source, an index and a kind that exist
    for (Py_ssize_t t = 0; t < lengths[i]; ++t)
    {
      const int64_t * term = (i ? law.update_terms : law.output_terms) + 3 * t;
      const bool ok = (term[0] == 0 && term[1] >= 0 && term[1] < nx) || (term[0] == 1 && term[1] >= 0 && term[1] < 3)
                      || (i == 1 && term[0] == 2 && term[1] == 0);
      if (!ok || (term[2] != 1 && term[2] != 2))
      {
        PyErr_Format(PyExc_ValueError, "law term %zd of the %s is not a (source, index, kind) that exists", t,
                     i ? "state update" : "output");
        return false;
      }
    }
  return true;
}

const char SAMPLES_DOC[] =
  "samples(control_model, control_datas, plant_model, plant_datas, q, v, dt, substeps, hold, active, stops,\n"
  "        hooks, law, sensing, logs, ref, times, k0, max_speed) -> int\n"
  "\n"
  "Samples k0, k0 + 1, ... of armlaws.sim.loop.simulate_columns for every column: at each, the log rows\n"
  "of q and v, the measurement, the law's update, eq. (10) at the sample by RNEA on the controller's\n"
  "model, the log rows of the torque (as delivered: within each saturation's limits and the motors'\n"
  "envelope) and of u_c, then\n"
  "(but at the last sample) the period of ``advance`` for each active column. Stops after the last\n"
  "sample or after the period of a sample at which an active column's joint speed is not <= max_speed\n"
  "[rad/s] (or not finite), and returns that sample's index. q, v: writable (N, nv). hold, active,\n"
  "stops: as ``advance``'s. hooks: a tuple of the plant's torque hooks in its order, each (0, the 5\n"
  "saturation arrays of ``advance``), (1, slots, width, kind, start, end, magnitude, dts, joints,\n"
  "table, table_length) for the stacked disturbances or (2, delays (N,) [s], tolerance [s], kept rows,\n"
  "a ``delay_state``) for the stacked actuation delay without jitter or (3, gain, resistance, back_emf,\n"
  "ratio, voltage, current_limit, steps int64, peak_voltage, peak_current, peak_delivered, each\n"
  "(nv, N), first (2, N)) for the stacked DC motors (the log's torque: within their envelope). law: a list of the laws, each (x, nx,\n"
  "output_terms, output_coefs, update_terms, update_coefs, columns) over its G columns (int64 (G,);\n"
  "the laws' columns cover every column once; LinearLaw.compiled_terms; x (G, nx, nv) writable).\n"
  "sensing: None or (q_noise, v_noise (each None or (samples, N, nv)), q_quantum (N,), v_quantum\n"
  "(N,)). logs: (log_q, log_v,\n"
  "log_tau, log_u), each writable (samples, N, nv); ref (samples, N, nv); times (samples,) [s].\n"
  "Every array float64 (int64, uint8 where said), C-contiguous, passed flat.";

PyObject * samples(PyObject *, PyObject * args)
{
  PyObject *cm_object, *cds_object, *pm_object, *pds_object, *q_object, *v_object;
  PyObject *active_object, *stops_object, *hooks_object, *law_object, *sensing_object, *logs_object;
  PyObject *ref_object, *times_object;
  double dt, max_speed;
  long substeps;
  int hold;
  Py_ssize_t k0;
  if (!PyArg_ParseTuple(args, "OOOOOOdlpOOOOOOOOnd:samples", &cm_object, &cds_object, &pm_object, &pds_object,
                        &q_object, &v_object, &dt, &substeps, &hold, &active_object, &stops_object, &hooks_object,
                        &law_object, &sensing_object, &logs_object, &ref_object, &times_object, &k0, &max_speed))
    return nullptr;
  Model *cm, *pm;
  std::vector<Data *> cds, pds;
  if (!models_and_datas("samples", cm_object, cds_object, pm_object, pds_object, cm, pm, cds, pds)
      || !check_step("samples", dt, substeps))
    return nullptr;
  const Py_ssize_t nv = pm->nv;
  const Py_ssize_t n = columns_of(q_object, nv);
  if (n < 1)
    return nullptr;
  Buffer q("q", q_object, "float64", n, nv, true), v("v", v_object, "float64", n, nv, true),
    active("active", active_object, "uint8", n, -1, false);
  const Py_ssize_t count = leading_length(times_object, 1);
  if (!(q.ok() && v.ok() && active.ok()))
    return nullptr;
  if (count < 1 || k0 < 0 || k0 >= count)
  {
    PyErr_Format(PyExc_ValueError, "samples needs times of at least one sample and 0 <= k0 < samples (k0=%zd)", k0);
    return nullptr;
  }
  Buffer times("times", times_object, "float64", count, -1, false);
  Buffer ref("ref", ref_object, "float64", count * n * nv, -1, false);
  if (!(times.ok() && ref.ok()))
    return nullptr;
  std::vector<std::unique_ptr<Buffer>> held;
  if (!PyTuple_Check(logs_object) || PyTuple_Size(logs_object) != 4)
  {
    PyErr_SetString(PyExc_TypeError, "logs must be a tuple (log_q, log_v, log_tau, log_u)");
    return nullptr;
  }
  const char * log_names[4] = {"log_q", "log_v", "log_tau", "log_u"};
  for (Py_ssize_t i = 0; i < 4; ++i)
  {
    held.emplace_back(new Buffer(log_names[i], PyTuple_GetItem(logs_object, i), "float64", count * n * nv, -1, true));
    if (!held.back()->ok())
      return nullptr;
  }
  double * logs[4] = {held[0]->data<double>(), held[1]->data<double>(), held[2]->data<double>(),
                      held[3]->data<double>()};
  Stops stops{};
  if (stops_object != Py_None && !parse_stops(stops_object, n, nv, held, stops))
    return nullptr;
  Period period{cm, pm, q.data<double>(), v.data<double>(), active.data<uint8_t>(), n, nv,
                dt, substeps, hold != 0, stops_object != Py_None ? &stops : nullptr, {}};
  Hooks store;
  if (!parse_hooks(hooks_object, n, nv, held, store, period.hooks))
    return nullptr;
  if (!PyList_Check(law_object) || PyList_Size(law_object) < 1)
  {
    PyErr_SetString(PyExc_TypeError, "law must be a list of tuples (x, nx, output_terms, output_coefs, "
                                     "update_terms, update_coefs, columns)");
    return nullptr;
  }
  std::vector<Law> laws;
  std::vector<Py_ssize_t> law_of(n, -1), slot_of(n, -1);
  Py_ssize_t nx_max = 0;
  for (Py_ssize_t i = 0; i < PyList_Size(law_object); ++i)
  {
    Law law{};
    if (!parse_law(PyList_GetItem(law_object, i), n, nv, held, law))
      return nullptr;
    const int64_t * columns = held.back()->data<int64_t>();
    for (Py_ssize_t slot = 0; slot < law.columns; ++slot)
    {
      const int64_t c = columns[slot];
      if (c < 0 || c >= n || law_of[c] >= 0)
      {
        PyErr_Format(PyExc_ValueError, "law %zd's columns must be distinct columns of the %zd (got %lld)", i, n,
                     static_cast<long long>(c));
        return nullptr;
      }
      law_of[c] = static_cast<Py_ssize_t>(laws.size());
      slot_of[c] = slot;
    }
    nx_max = std::max(nx_max, law.nx);
    laws.push_back(law);
  }
  if (std::any_of(law_of.begin(), law_of.end(), [](Py_ssize_t l) { return l < 0; }))
  {
    PyErr_SetString(PyExc_ValueError, "the laws' columns must cover every column");
    return nullptr;
  }
  Sensing sensing{};
  if (sensing_object != Py_None)
  {
    if (!PyTuple_Check(sensing_object) || PyTuple_Size(sensing_object) != 4)
    {
      PyErr_SetString(PyExc_TypeError, "sensing must be None or a tuple (q_noise, v_noise, q_quantum, v_quantum)");
      return nullptr;
    }
    const double * noise[2] = {nullptr, nullptr};
    for (int i = 0; i < 2; ++i)
    {
      PyObject * item = PyTuple_GetItem(sensing_object, i);
      if (item == Py_None)
        continue;
      held.emplace_back(new Buffer(i ? "v_noise" : "q_noise", item, "float64", count * n * nv, -1, false));
      if (!held.back()->ok())
        return nullptr;
      noise[i] = held.back()->data<double>();
    }
    const Spec quanta[2] = {{"q_quantum", "float64", n, -1, false}, {"v_quantum", "float64", n, -1, false}};
    const size_t qs = held.size();
    for (int i = 0; i < 2; ++i)
    {
      held.emplace_back(new Buffer(quanta[i].name, PyTuple_GetItem(sensing_object, 2 + i), "float64", n, -1, false));
      if (!held.back()->ok())
        return nullptr;
    }
    sensing = Sensing{noise[0], noise[1], held[qs]->data<double>(), held[qs + 1]->data<double>()};
  }
  const Samples run{period, laws, law_of, slot_of, sensing_object != Py_None ? &sensing : nullptr, logs[0], logs[1],
                    logs[2], logs[3], ref.data<double>(), times.data<double>(), count, max_speed};
  const Py_ssize_t workers = std::min<Py_ssize_t>(static_cast<Py_ssize_t>(cds.size()), n);
  std::vector<std::unique_ptr<Scratch>> scratch;
  for (Py_ssize_t w = 0; w < workers; ++w)
    scratch.emplace_back(new Scratch(nv, nx_max));
  std::vector<char> flagged(workers, 0);
  Py_ssize_t k = k0;
  std::string error;
  // Between blocks of samples, with the GIL, a pending signal's handler runs (PyErr_CheckSignals):
  // a stop (SIGTERM, Ctrl-C) raised there leaves this call at a sample's boundary, as it leaves the
  // Python loop, instead of waiting for the whole run. A block is about SIGNAL_BLOCK column-samples
  // (tens of milliseconds); the samples are the same whatever the blocks.
  const Py_ssize_t block = std::max<Py_ssize_t>(1, SIGNAL_BLOCK / std::max<Py_ssize_t>(n, 1));
  if (workers == 1)  // one thread: blocks of samples in one go each
    for (;;)
    {
      bool done = false;
      const Py_ssize_t last = std::min(count - 1, k + block - 1);
      error = on_threads(1, [&](Py_ssize_t) {
        for (;; ++k)
        {
          bool any = false;
          for (Py_ssize_t c = 0; c < n; ++c)
            any = sample_column(run, *cds[0], *pds[0], k, c, *scratch[0]) || any;
          if (any || k == count - 1)
          {
            done = true;
            break;
          }
          if (k == last)
            break;
        }
      });
      if (!error.empty() || done)
        break;
      ++k;  // the sample after the block's last
      if (PyErr_CheckSignals() != 0)
        return nullptr;
    }
  else  // a block of columns per thread, sample by sample (the divergence test holds every column)
    for (;; ++k)
    {
      error = on_threads(workers, [&](Py_ssize_t w) {
        bool any = false;
        for (Py_ssize_t c = n * w / workers; c < n * (w + 1) / workers; ++c)
          any = sample_column(run, *cds[w], *pds[w], k, c, *scratch[w]) || any;
        flagged[w] = any;
      });
      if (!error.empty() || k == count - 1 || std::any_of(flagged.begin(), flagged.end(), [](char f) { return f; }))
        break;
      if ((k - k0 + 1) % block == 0 && PyErr_CheckSignals() != 0)
        return nullptr;
    }
  if (!error.empty())
  {
    PyErr_SetString(PyExc_RuntimeError, error.c_str());
    return nullptr;
  }
  return PyLong_FromSsize_t(k);
}

const char FRAME_POSITIONS_DOC[] =
  "frame_positions(model, data, q, frame_id, out) -> None\n"
  "\n"
  "The position [m] of frame ``frame_id`` at every configuration: for each row of q, float64\n"
  "C-contiguous (n, nq), forwardKinematics then updateFramePlacement (Pinocchio's, the calls\n"
  "armlaws.sim.kinematics.tool.positions makes through its Python bindings), the frame's\n"
  "translation into that row of out, writable float64 C-contiguous (n, 3).";

PyObject * frame_positions(PyObject *, PyObject * args)
{
  PyObject *model_object, *data_object, *q_object, *out_object;
  long frame;
  if (!PyArg_ParseTuple(args, "OOOlO:frame_positions", &model_object, &data_object, &q_object, &frame, &out_object))
    return nullptr;
  Model * model = unwrap<Model>(model_object);
  Data * data = unwrap<Data>(data_object);
  if (!model || !data)
  {
    PyErr_SetString(PyExc_TypeError, "frame_positions takes a pinocchio Model and one of its Data");
    return nullptr;
  }
  if (frame < 0 || frame >= static_cast<long>(model->nframes))
  {
    PyErr_Format(PyExc_ValueError, "frame_id=%ld must be one of the model's %d frames", frame, model->nframes);
    return nullptr;
  }
  const Py_ssize_t n = leading_length(q_object, 2);
  if (n < 0)
  {
    PyErr_Format(PyExc_ValueError, "q must be a float64 array of shape (n, %d)", model->nq);
    return nullptr;
  }
  const Py_ssize_t nq = model->nq;
  Buffer q("q", q_object, "float64", n, nq, false), out("out", out_object, "float64", n, 3, true);
  if (!(q.ok() && out.ok()))
    return nullptr;
  const double * rows = q.data<double>();
  double * positions = out.data<double>();
  const pinocchio::FrameIndex fid = static_cast<pinocchio::FrameIndex>(frame);
  const std::string error = on_threads(1, [&](Py_ssize_t) {
    for (Py_ssize_t i = 0; i < n; ++i)
    {
      pinocchio::forwardKinematics(*model, *data, Eigen::Map<const Vector>(rows + i * nq, nq));
      const auto & p = pinocchio::updateFramePlacement(*model, *data, fid).translation();
      for (int j = 0; j < 3; ++j)
        positions[3 * i + j] = p[j];
    }
  });
  if (!error.empty())
  {
    PyErr_SetString(PyExc_RuntimeError, error.c_str());
    return nullptr;
  }
  Py_RETURN_NONE;
}

PyMethodDef METHODS[] = {{"advance", advance, METH_VARARGS, ADVANCE_DOC},
                         {"samples", samples, METH_VARARGS, SAMPLES_DOC},
                         {"frame_positions", frame_positions, METH_VARARGS, FRAME_POSITIONS_DOC},
                         {"delay_state", delay_state, METH_VARARGS, DELAY_STATE_DOC},
                         {nullptr, nullptr, 0, nullptr}};

PyModuleDef MODULE = {
  PyModuleDef_HEAD_INIT, "_advance",
  "The compiled physics steps of one control period, or of whole samples, for N columns, and a "
  "frame's positions along a trajectory (see armlaws.sim.compiled).",
  -1, METHODS};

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
