// The sampled closed loop compiled: the paper's controllers on coop-pin's closed-chain plant
// (`Loop`) or on MuJoCo's (`MujocoLoop`), over one plant-independent part (`LoopCore`).
//
// One sample here is one sample of `coop_pin.simulate.simulate_sampled` with coop-pin's Pinocchio
// plant (`coop_pin.plant.plant.Plant`) or `coop_pin.plant.mujoco.MujocoPlant` and
// `DecentralizedController`s, operation for operation: the plant's constraint solve (or MuJoCo's
// mj_forward and mj_step), sensors, ground truth and integrator (`plant/dynamics.py`,
// `plant/sensors.py`, `plant/integrators.py`, `plant/mujoco.py`), and each robot's law (`Law`,
// which the Python loop calls too, through `LawStep`: `SampledLaw.step`). The log row is the
// recorder's (`simulate._Recorder`). The tests hold the two loops' logs equal bit for bit.
//
// Python drives it (`coop_pin/compiled_loop.py`): it fills the arrays, runs blocks of samples and
// reads the state back. A sample that could end the run or raise (a reading that is not finite,
// a sample off its instant, a singular J J' or M, a logged value that is not finite, a grasp
// residual near the divergence bound) is not computed here: `run` stops before it, with nothing
// of it changed, and Python's loop computes it and says why.
//
// Pinocchio is the `pin` wheel's own library (libpinocchio_default, loaded by `import
// pinocchio`); its models come from Python objects through boost.python's registry. MuJoCo is
// the library `import mujoco` loaded, its functions found by name (`bind_mujoco`).

#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <cmath>
#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include <boost/python.hpp>

#define NPY_NO_DEPRECATED_API NPY_1_7_API_VERSION
#include <numpy/arrayobject.h>

#include <pinocchio/algorithm/constrained-dynamics.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/algorithm/regressor.hpp>
#include <pinocchio/multibody.hpp>
#include <pinocchio/spatial.hpp>

#ifdef COOP_PIN_WITH_MUJOCO  // the headers of the mujoco wheel the build found (hatch_build.py)
#include <dlfcn.h>
#include <mujoco/mujoco.h>
#endif

namespace bp = boost::python;
namespace pin = pinocchio;

using Model = pin::Model;
using Data = pin::Data;
using Vector = Eigen::VectorXd;
using ConstraintModels = pin::RigidConstraintModelVector;
using ConstraintDatas = pin::RigidConstraintDataVector;

namespace {

// ---------------------------------------------------------------------------------------------
// Arrays from Python: float64, C-contiguous, of a stated size. The Python side keeps every array
// it passes alive and unresized while this object may read or write it.

double* array_data(const bp::object& array, Py_ssize_t size, const char* name) {
  Py_buffer view;
  if (PyObject_GetBuffer(array.ptr(), &view, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | PyBUF_WRITABLE))
    bp::throw_error_already_set();
  const bool is_double = view.format && std::string(view.format) == "d";
  const Py_ssize_t count = view.len / static_cast<Py_ssize_t>(sizeof(double));
  double* data = static_cast<double*>(view.buf);
  PyBuffer_Release(&view);
  if (!is_double || count != size)
    throw std::invalid_argument(std::string(name) + ": expected " + std::to_string(size) +
                                " float64 entries, C-contiguous and writable");
  return data;
}

// A read-only float64 C-contiguous array of `size` entries (a ValueError naming it otherwise).
const double* array_in(const bp::object& array, Py_ssize_t size, const char* name) {
  Py_buffer view;
  const bool readable = PyObject_GetBuffer(array.ptr(), &view, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) == 0;
  if (!readable) PyErr_Clear();
  const bool is_double = readable && view.format && std::string(view.format) == "d";
  const double* data = readable ? static_cast<const double*>(view.buf) : nullptr;
  const Py_ssize_t count = readable ? view.len / static_cast<Py_ssize_t>(sizeof(double)) : -1;
  if (readable) PyBuffer_Release(&view);
  if (!is_double || count != size)
    throw std::invalid_argument(std::string(name) + ": expected a C-contiguous float64 array of " +
                                std::to_string(size) + " entries");
  return data;
}

// A 3 x 3 float64 matrix of any strides (a view of Pinocchio's column-major rotation too), row-major.
void matrix3_in(const bp::object& array, const char* name, double out[9]) {
  Py_buffer view;
  const bool readable = PyObject_GetBuffer(array.ptr(), &view, PyBUF_RECORDS_RO) == 0;
  if (!readable) PyErr_Clear();
  const bool ok = readable && view.format && std::string(view.format) == "d" && view.ndim == 2 &&
                  view.shape[0] == 3 && view.shape[1] == 3;
  if (ok) {
    const char* base = static_cast<const char*>(view.buf);
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j)
        out[3 * i + j] = *reinterpret_cast<const double*>(base + i * view.strides[0] +
                                                          j * view.strides[1]);
  }
  if (readable) PyBuffer_Release(&view);
  if (!ok) throw std::invalid_argument(std::string(name) + ": expected a 3 x 3 float64 array");
}

bp::object new_array(const double* values, npy_intp rows, npy_intp columns = 0) {
  npy_intp dims[2] = {rows, columns};
  PyObject* array = PyArray_SimpleNew(columns ? 2 : 1, dims, NPY_DOUBLE);
  if (array == nullptr) bp::throw_error_already_set();
  double* out = static_cast<double*>(PyArray_DATA(reinterpret_cast<PyArrayObject*>(array)));
  const npy_intp size = columns ? rows * columns : rows;
  for (npy_intp j = 0; j < size; ++j) out[j] = values[j];
  return bp::object(bp::handle<>(array));
}

std::vector<int> int_list(const bp::object& values) {
  std::vector<int> out;
  for (Py_ssize_t i = 0; i < bp::len(values); ++i) out.push_back(bp::extract<int>(values[i]));
  return out;
}

template <typename T>
const T& extracted(const bp::object& object, const char* what) {
  bp::extract<const T&> ex(object);
  if (!ex.check()) throw std::invalid_argument(std::string("expected ") + what);
  return ex();
}

struct WithoutGil {  // the GIL released for a scope (taken back on exceptions too)
  PyThreadState* state = PyEval_SaveThread();
  ~WithoutGil() { PyEval_RestoreThread(state); }
};

// ---------------------------------------------------------------------------------------------
// Small dense algebra of the law: row-major, a robot's size.

int cholesky(double* A, int n) {  // A = L L' in place, L in the lower triangle; 0 or info
  for (int j = 0; j < n; ++j) {
    double d = A[j * n + j];
    for (int k = 0; k < j; ++k) d -= A[j * n + k] * A[j * n + k];
    if (!(d > 0.0)) return j + 1;
    d = std::sqrt(d);
    A[j * n + j] = d;
    for (int i = j + 1; i < n; ++i) {
      double s = A[i * n + j];
      for (int k = 0; k < j; ++k) s -= A[i * n + k] * A[j * n + k];
      A[i * n + j] = s / d;
    }
  }
  return 0;
}

void cholesky_solve(const double* L, int n, double* x) {  // x <- (L L')^-1 x
  for (int i = 0; i < n; ++i) {
    double s = x[i];
    for (int k = 0; k < i; ++k) s -= L[i * n + k] * x[k];
    x[i] = s / L[i * n + i];
  }
  for (int i = n - 1; i >= 0; --i) {
    double s = x[i];
    for (int k = i + 1; k < n; ++k) s -= L[k * n + i] * x[k];
    x[i] = s / L[i * n + i];
  }
}

void matvec_t(const double* A, const double* x, int rows, int cols, double* y) {  // y = A' x
  for (int j = 0; j < cols; ++j) y[j] = 0.0;
  for (int i = 0; i < rows; ++i)
    for (int j = 0; j < cols; ++j) y[j] += A[i * cols + j] * x[i];
}

std::vector<double> flat(const bp::object& array, Py_ssize_t size, const char* name) {
  const double* data = array_data(array, size, name);
  return std::vector<double>(data, data + size);
}

// ---------------------------------------------------------------------------------------------
// One robot's controller: `DecentralizedController.update` on time, its law by `SampledLaw.step`.

struct Plan {  // one robot's rows of the plan (`DesiredTable.robots[i]`)
  const double *q, *dq, *ddq, *translation, *rotation, *dp, *ddp, *force, *wrench;
};

struct Law {
  const Model& model;            // the robot as the controller believes it
  const Model& regressor_model;  // the regressor's (`PinocchioRegressor.model`)
  Data data, regressor_data;
  int frame, n, o, p, pb, nf;
  std::vector<int> rows, base_columns;
  std::vector<double> A, S, beta, gamma, K, Gamma;  // the constant maps, row-major
  double k_f, dt, timing_tolerance;
  bool adapts, orientation;
  Plan plan{};
  // the controller's state: (qh, ph, DF, theta_hat) ahead, the applied (qh, ph, DF), the clock
  Vector qh, ph, DF, theta, applied_qh, applied_ph, applied_DF;
  double t_last = 0.0;
  bool has_previous = false;
  std::vector<double> previous_Y, previous_carry;
  // this sample's results (committed by `commit`), then the terms of the last sample
  Vector q, dq_o, zero, tau, theta_next, qh_next, ph_next, DF_next, z, dq_r, Dp, force;
  std::vector<double> Y, carry;
  Vector last_z, last_dq_o, last_dq_r, last_Dp;  // the terms of the last sample committed
  // work
  std::vector<double> J, Jd, G, Mf, u, v, e, rhs, sigma, increment, a, c, ph_partial, ddq,
      force_error;
  Eigen::Matrix<double, 6, Eigen::Dynamic> J6, Jd6;
  const char* singular = "";  // the last singular factorization, and its info
  int singular_info = 0;

  Law(const Model& model, const Model& regressor_model, int frame, const bp::object& axes,
      const bp::object& base_columns_, int full_columns, const bp::object& observer_map,
      const bp::object& sigma_map, const bp::object& beta_, const bp::object& gamma_,
      const bp::object& K_, const bp::object& Gamma_, double k_f, double dt,
      double timing_tolerance)
      : model(model), regressor_model(regressor_model), data(model), regressor_data(regressor_model),
        frame(frame), n(model.nv), k_f(k_f), dt(dt), timing_tolerance(timing_tolerance) {
    rows = int_list(axes);
    base_columns = int_list(base_columns_);
    o = static_cast<int>(rows.size());
    pb = static_cast<int>(base_columns.size());
    p = pb + n;
    nf = full_columns;
    A = flat(observer_map, 36 * n * n, "observer_map");
    S = flat(sigma_map, 6 * n * n, "sigma_map");
    beta = flat(beta_, o * o, "beta");
    gamma = flat(gamma_, o * o, "gamma");
    K = flat(K_, n * n, "K");
    Gamma = flat(Gamma_, p * p, "Gamma");
    adapts = false;
    for (double g : Gamma) adapts = adapts || g != 0.0;
    orientation = false;
    for (int r : rows) orientation = orientation || r >= 3;
    for (Vector* x : {&qh, &ph, &applied_qh, &applied_ph, &q, &dq_o, &zero, &tau, &qh_next,
                      &ph_next, &z, &dq_r, &last_z, &last_dq_o, &last_dq_r})
      x->setZero(n);
    for (Vector* x : {&DF, &applied_DF, &DF_next, &Dp, &force, &last_Dp}) x->setZero(o);
    theta.setZero(p);
    theta_next.setZero(p);
    previous_Y.assign(n * p, 0.0);
    previous_carry.assign(n, 0.0);
    Y.assign(n * p, 0.0);
    carry.assign(n, 0.0);
    for (auto* w : {&u, &e, &force_error}) w->assign(o, 0.0);
    for (auto* w : {&v, &rhs, &sigma, &a, &c, &ph_partial, &ddq}) w->assign(n, 0.0);
    J.assign(o * n, 0.0);
    Jd.assign(o * n, 0.0);
    G.assign(o * o, 0.0);
    Mf.assign(n * n, 0.0);
    increment.assign(p, 0.0);
    J6.setZero(6, n);
    Jd6.setZero(6, n);
  }

  // The torque of sample k from encoder reading q_in and the world wrench, into the results;
  // false (nothing changed) when Python's `update` would not take this sample on time or would
  // raise in the law (SingularConstraint).
  bool compute(const double* q_in, const double* wrench, int k, double t) {
    if (!(std::fabs(t - t_last - dt) <= timing_tolerance)) return false;
    for (int j = 0; j < n; ++j) q[j] = q_in[j];
    for (int i = 0; i < o; ++i) force[i] = wrench[rows[i]];
    return law_at(k, nullptr);
  }

  // `SampledLaw.step` at q, force and the state, on plan row k: the torque and the states one
  // period ahead into the results; `velocity` (n, or null) replaces dq_o. False when J J' or M
  // is singular (`singular` says which).
  bool law_at(int k, const double* velocity) {
    observe(k);
    if (velocity != nullptr)
      for (int j = 0; j < n; ++j) dq_o[j] = velocity[j];
    pin::computeJointJacobiansTimeVariation(model, data, q, dq_o);
    pin::updateFramePlacement(model, data, frame);
    if (!reference(k)) return false;
    const auto& full = pin::computeJointTorqueRegressor(regressor_model, regressor_data, q, dq_r, zero);
    pin::crba(model, data, q, pin::Convention::LOCAL);
    data.M.triangularView<Eigen::StrictlyLower>() =
        data.M.transpose().triangularView<Eigen::StrictlyLower>();  // as pin.crba returns it
    return torque(k, full);
  }

  // [z, dq_o, qh+, a, c, ph + dt l Lambda z] = A [q, qh, ph, q_d, dq_d, ddq_d]: (10), (13), (24)
  void observe(int k) {
    const double* inputs[6] = {q.data(), qh.data(), ph.data(), plan.q + k * n, plan.dq + k * n,
                               plan.ddq + k * n};
    double* outputs[6] = {z.data(), dq_o.data(), qh_next.data(), a.data(), c.data(),
                          ph_partial.data()};
    for (int r = 0; r < 6 * n; ++r) {
      double s = 0.0;
      for (int m = 0; m < 6; ++m)
        for (int j = 0; j < n; ++j) s += A[r * 6 * n + m * n + j] * inputs[m][j];
      outputs[r / n][r % n] = s;
    }
  }

  // dq_r (11); Dp, ddq_r_hat (17) and the force error (15) kept (`SampledLaw.step_numpy`).
  bool reference(int k) {
    const auto& placement = data.oMf[frame];
    const double* pd = plan.translation + 3 * k;
    const double* Rd = plan.rotation + 9 * k;  // row-major
    const double* dpd = plan.dp + o * k;
    const double* ddpd = plan.ddp + o * k;
    const double* fd = plan.force + o * k;
    Eigen::Vector3d log = Eigen::Vector3d::Zero();
    if (orientation) {  // log3(R R_d'), Pinocchio's log3 of the relative rotation
      const auto& R = placement.rotation();
      Eigen::Matrix3d relative;
      for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j)
          relative(i, j) = R(i, 0) * Rd[3 * j] + R(i, 1) * Rd[3 * j + 1] + R(i, 2) * Rd[3 * j + 2];
      log = pin::log3(relative);
    }
    J6.setZero();
    Jd6.setZero();
    pin::getFrameJacobian(model, data, frame, pin::LOCAL_WORLD_ALIGNED, J6);
    pin::getFrameJacobianTimeVariation(model, data, frame, pin::LOCAL_WORLD_ALIGNED, Jd6);
    double error6[6];
    for (int m = 0; m < 3; ++m) {
      error6[m] = placement.translation()[m] - pd[m];
      error6[3 + m] = log[m];
    }
    for (int i = 0; i < o; ++i) {
      for (int j = 0; j < n; ++j) {
        J[i * n + j] = J6(rows[i], j);
        Jd[i * n + j] = Jd6(rows[i], j);
      }
      Dp[i] = error6[rows[i]];
    }
    for (int i = 0; i < o; ++i)  // G = J J'
      for (int m = 0; m < o; ++m) {
        double s = 0.0;
        for (int j = 0; j < n; ++j) s += J[i * n + j] * J[m * n + j];
        G[i * o + m] = s;
      }
    if ((singular_info = cholesky(G.data(), o))) {
      singular = "J J' is not positive definite (potrf info ";
      return false;
    }
    for (int i = 0; i < o; ++i) {  // u = G^-1 (b - J a), b = dp_d - beta Dp + gamma DF
      double s = dpd[i];
      for (int m = 0; m < o; ++m) s += gamma[i * o + m] * DF[m] - beta[i * o + m] * Dp[m];
      for (int j = 0; j < n; ++j) s -= J[i * n + j] * a[j];
      u[i] = s;
    }
    cholesky_solve(G.data(), o, u.data());
    matvec_t(J.data(), u.data(), o, n, dq_r.data());  // (11): dq_r = a + J' u
    matvec_t(Jd.data(), u.data(), o, n, v.data());    // v = c + Jdot' u
    for (int j = 0; j < n; ++j) {
      dq_r[j] += a[j];
      v[j] += c[j];
    }
    for (int i = 0; i < o; ++i) force_error[i] = force[i] - fd[i];
    for (int i = 0; i < o; ++i) {  // e = Jdot dq_r + J v - ddp_d + beta (J dq_o - dp_d) - gamma fe
      double s = -ddpd[i];
      for (int j = 0; j < n; ++j) s += Jd[i * n + j] * dq_r[j] + J[i * n + j] * v[j];
      for (int m = 0; m < o; ++m) s -= gamma[i * o + m] * force_error[m];
      e[i] = s;
    }
    for (int m = 0; m < o; ++m) {
      double s = -dpd[m];
      for (int j = 0; j < n; ++j) s += J[m * n + j] * dq_o[j];
      for (int i = 0; i < o; ++i) e[i] += beta[i * o + m] * s;
    }
    cholesky_solve(G.data(), o, e.data());
    matvec_t(J.data(), e.data(), o, n, ddq.data());  // (17): ddq_r_hat = v - J' G^-1 e
    for (int j = 0; j < n; ++j) ddq[j] = v[j] - ddq[j];
    return true;
  }

  // The torque (22), theta_hat after (47), (25) and (15) (`SampledLaw.step_numpy`).
  bool torque(int k, const Eigen::MatrixXd& full) {
    const double* fd = plan.force + o * k;
    const auto& M = data.M;  // symmetric
    for (int i = 0; i < n; ++i) {  // Y = [full regressor's base columns, diag(dq_r)]
      for (int j = 0; j < pb; ++j) Y[i * p + j] = full(i, base_columns[j]);
      for (int j = 0; j < n; ++j) Y[i * p + pb + j] = i == j ? dq_r[i] : 0.0;
    }
    const double* parts[3] = {q.data(), z.data(), dq_r.data()};
    for (int i = 0; i < 2 * n; ++i) {  // sigma = S [q, z, dq_r]: this sample's part, the carry
      double s = 0.0;
      for (int m = 0; m < 3; ++m)
        for (int j = 0; j < n; ++j) s += S[i * 3 * n + m * n + j] * parts[m][j];
      if (i < n)
        sigma[i] = s;
      else
        carry[i - n] = s;
    }
    theta_next = theta;
    if (adapts && has_previous) {  // (47): thh -= Gamma Y_{k-1}' (sigma_k - sigma_{k-1})
      for (int i = 0; i < n; ++i) sigma[i] += previous_carry[i];
      matvec_t(previous_Y.data(), sigma.data(), n, p, increment.data());
      for (int i = 0; i < p; ++i) {
        double s = 0.0;
        for (int m = 0; m < p; ++m) s += Gamma[i * p + m] * increment[m];
        theta_next[i] -= s;
      }
    }
    for (int i = 0; i < o; ++i) {  // the two force terms: f_d - k_f DF (22), fe + k_f DF (25)
      e[i] = fd[i] - k_f * DF[i];
      u[i] = force_error[i] + k_f * DF[i];
    }
    matvec_t(J.data(), e.data(), o, n, rhs.data());
    for (int i = 0; i < n; ++i) {  // (22)
      double s = -rhs[i];
      for (int j = 0; j < n; ++j) s += M(j, i) * ddq[j] + K[i * n + j] * (dq_r[j] - dq_o[j]);
      for (int j = 0; j < p; ++j) s += Y[i * p + j] * theta_next[j];
      tau[i] = s;
    }
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j) Mf[i * n + j] = M(j, i);  // row-major = column-major: M = M'
    matvec_t(J.data(), u.data(), o, n, rhs.data());
    if ((singular_info = cholesky(Mf.data(), n))) {
      singular = "the mass matrix is not positive definite (info ";
      return false;
    }
    cholesky_solve(Mf.data(), n, rhs.data());  // M^-1 J' (fe + k_f DF)
    for (int j = 0; j < n; ++j) ph_next[j] = ph_partial[j] + dt * (ddq[j] + rhs[j]);  // (25)
    for (int i = 0; i < o; ++i) DF_next[i] = DF[i] + dt * force_error[i];             // (15)
    return true;
  }

  // `DecentralizedController._take_step`: the states advance; the terms become the previous.
  void commit(double t) {
    applied_qh = qh;
    applied_ph = ph;
    applied_DF = DF;
    qh = qh_next;
    ph = ph_next;
    DF = DF_next;
    theta = theta_next;
    t_last = t;
    previous_Y = Y;
    previous_carry = carry;
    has_previous = true;
    last_z = z;
    last_dq_o = dq_o;
    last_dq_r = dq_r;
    last_Dp = Dp;
  }
};

// ---------------------------------------------------------------------------------------------
// `SampledLaw.step` for the Python loop (your own plant, MuJoCo, hardware): one sample of one
// robot's law by the compiled loop's own `Law`, on the arrays of Python's call; new arrays out.

class LawStep {
 public:
  LawStep(const bp::object& model, const bp::object& regressor_model, int frame,
          const bp::object& axes, const bp::object& base_columns, int full_columns,
          const bp::object& observer_map, const bp::object& sigma_map, const bp::object& beta,
          const bp::object& gamma, const bp::object& K, const bp::object& Gamma, double k_f,
          double dt)
      : model_(model), regressor_model_(regressor_model),
        law_(extracted<Model>(model, "a pinocchio.Model"),
             extracted<Model>(regressor_model, "a pinocchio.Model"), frame, axes, base_columns,
             full_columns, observer_map, sigma_map, beta, gamma, K, Gamma, k_f, dt, 0.0) {
    for (int r : law_.rows)
      if (r < 0 || r > 5) throw std::invalid_argument("axes must be rows 0-5 of a 6D Jacobian");
  }

  // (tau, theta_hat applied, qh+, ph+, DF+, z, dq_o, dq_r, Dp, Y, carry): `SampledLaw.step`'s
  // results for encoder reading q and the task-axis force; desired = (q_d, dq_d, ddq_d, the
  // target's rotation and translation, dp_d, ddp_d, f_d), state = (qh, ph, DF, theta_hat),
  // previous = (Y, carry) of the last sample or None, velocity None for the observer's.
  bp::tuple step(const bp::object& q, const bp::object& force, const bp::object& desired,
                 const bp::object& state, const bp::object& previous,
                 const bp::object& velocity) {
    Law& w = law_;
    const int n = w.n, o = w.o, p = w.p;
    const double* q_in = array_in(q, n, "q");
    const double* force_in = array_in(force, o, "force");
    matrix3_in(desired[3], "the target's rotation", rotation_);
    Plan row{array_in(desired[0], n, "q_d"), array_in(desired[1], n, "dq_d"),
             array_in(desired[2], n, "ddq_d"), array_in(desired[4], 3, "the target's translation"),
             rotation_, array_in(desired[5], o, "dp_d"), array_in(desired[6], o, "ddp_d"),
             array_in(desired[7], o, "force_d"), nullptr};
    copy_in(w.qh, array_in(state[0], n, "qh"));
    copy_in(w.ph, array_in(state[1], n, "ph"));
    copy_in(w.DF, array_in(state[2], o, "DF"));
    copy_in(w.theta, array_in(state[3], p, "theta_hat"));
    w.has_previous = !previous.is_none();
    if (w.has_previous) {
      const double* Y = array_in(previous[0], n * p, "previous.Y");
      const double* carry = array_in(previous[1], n, "previous.carry");
      w.previous_Y.assign(Y, Y + n * p);
      w.previous_carry.assign(carry, carry + n);
    }
    const double* v = velocity.is_none() ? nullptr : array_in(velocity, n, "velocity");
    for (int j = 0; j < n; ++j) w.q[j] = q_in[j];
    for (int i = 0; i < o; ++i) w.force[i] = force_in[i];
    w.plan = row;
    if (!w.law_at(0, v)) {
      const std::string message = w.singular + std::to_string(w.singular_info) + ")";
      bp::object error = bp::import("coop_pin.control.projector").attr("SingularConstraint");
      PyErr_SetString(error.ptr(), message.c_str());
      bp::throw_error_already_set();
    }
    return bp::make_tuple(new_array(w.tau.data(), n), new_array(w.theta_next.data(), p),
                          new_array(w.qh_next.data(), n), new_array(w.ph_next.data(), n),
                          new_array(w.DF_next.data(), o), new_array(w.z.data(), n),
                          new_array(w.dq_o.data(), n), new_array(w.dq_r.data(), n),
                          new_array(w.Dp.data(), o), new_array(w.Y.data(), n, p),
                          new_array(w.carry.data(), n));
  }

 private:
  static void copy_in(Vector& x, const double* values) {
    for (int j = 0; j < x.size(); ++j) x[j] = values[j];
  }

  bp::object model_, regressor_model_;  // kept alive: the law reads their models
  Law law_;
  double rotation_[9];
};

// ---------------------------------------------------------------------------------------------
// The loop, whatever the plant: the sensors, the laws, the held torques and the log rows of each
// sample (`simulate_sampled`'s `sample` and `_Recorder.record`). A plant's own part (its state,
// its step, its true wrenches and ground truth) is the four members a plant's loop writes.

class LoopCore {
 public:
  LoopCore(const bp::object& robot_sizes, const bp::object& torque_bounds, double dt,
           int substeps, double resolution, double encoder_noise, double force_noise)
      : dt_(dt), substeps_(substeps), resolution_(resolution), encoder_noise_(encoder_noise),
        force_noise_(force_noise) {
    sizes_ = int_list(robot_sizes);
    for (int s : sizes_) robot_dofs_ += s;
    bounds_ = flat(torque_bounds, robot_dofs_, "torque_bounds");
    for (double b : bounds_) saturates_ = saturates_ || std::isfinite(b);
    wrenches_.assign(6 * sizes_.size(), 0.0);
    held_.assign(robot_dofs_, 0.0);
    robot_q_.assign(robot_dofs_, 0.0);
    robot_v_.assign(robot_dofs_, 0.0);
    readings_.assign(robot_dofs_ + 6 * sizes_.size(), 0.0);
  }
  virtual ~LoopCore() = default;

  void add_robot(const bp::object& model, const bp::object& regressor_model, int frame,
                 const bp::object& axes, const bp::object& base_columns, int full_columns,
                 const bp::object& observer_map, const bp::object& sigma_map,
                 const bp::object& beta, const bp::object& gamma, const bp::object& K,
                 const bp::object& Gamma, double k_f, double dt, double timing_tolerance) {
    laws_.emplace_back(extracted<Model>(model, "a pinocchio.Model"),
                       extracted<Model>(regressor_model, "a pinocchio.Model"), frame, axes,
                       base_columns, full_columns, observer_map, sigma_map, beta, gamma, K, Gamma,
                       k_f, dt, timing_tolerance);
    if (laws_.back().n != sizes_.at(laws_.size() - 1))
      throw std::invalid_argument("a controller's model does not have its robot's joints");
  }

  // Robot i's plan: the arrays of `DesiredTable.robots[i]`, `samples` rows each.
  void set_plan(int i, int samples, const bp::object& q, const bp::object& dq,
                const bp::object& ddq, const bp::object& translation, const bp::object& rotation,
                const bp::object& dp, const bp::object& ddp, const bp::object& force,
                const bp::object& wrench) {
    Law& law = laws_.at(i);
    const int n = law.n, o = law.o;
    law.plan = Plan{array_data(q, samples * n, "plan q"), array_data(dq, samples * n, "plan dq"),
                    array_data(ddq, samples * n, "plan ddq"),
                    array_data(translation, samples * 3, "plan translation"),
                    array_data(rotation, samples * 9, "plan rotation"),
                    array_data(dp, samples * o, "plan dp"), array_data(ddp, samples * o, "plan ddp"),
                    array_data(force, samples * o, "plan force"),
                    array_data(wrench, samples * 6, "plan wrench")};
    samples_ = samples;
  }

  // The log table (`LogBuffer`'s rows: samples x width), written from row `count` on.
  void set_log(const bp::object& rows, int samples, int width) {
    if (width != row_width())
      throw std::invalid_argument("the log's row has " + std::to_string(width) +
                                  " columns; the compiled loop writes " +
                                  std::to_string(row_width()));
    log_ = array_data(rows, static_cast<Py_ssize_t>(samples) * width, "log rows");
    log_width_ = width;
  }

  // The standard normal draws of samples first..first + count - 1 (`Sensors.rng`'s, in order).
  void set_normals(const bp::object& normals, int first, int count) {
    normals_ = array_data(normals, static_cast<Py_ssize_t>(count) * draws_per_sample(),
                          "normals");
    normals_first_ = first;
    normals_count_ = count;
  }

  int draws_per_sample() const {
    return (encoder_noise_ > 0 ? robot_dofs_ : 0) +
           (force_noise_ > 0 ? 6 * static_cast<int>(sizes_.size()) : 0);
  }

  // Samples first..last - 1 (each advances the plant to it first, but the run's first): the
  // number run, less when Python's loop must compute the next sample (see the header).
  int run(int first, int last, bool advance_first) {
    if (first < 0 || last > samples_ || log_ == nullptr)
      throw std::invalid_argument("run: samples out of the plan, or no log set");
    if (draws_per_sample() && (first < normals_first_ || last > normals_first_ + normals_count_))
      throw std::invalid_argument("run: the sensors' normal draws do not cover these samples");
    int k = first;
    try {
      std::optional<WithoutGil> unlocked;  // re-taken however this ends
      if (releases_gil_) unlocked.emplace();
      for (; k < last; ++k) {
        if ((advance_first || k > first) && !advance()) break;
        advance_first = false;
        if (!sample(k)) break;
      }
    } catch (...) {  // (MuJoCo's error): the samples before k are in the log
      ran_to_ = k;
      throw;
    }
    ran_to_ = k;
    return k;
  }

  // The samples the log holds after the last `run` (0 before any): Python's count of them can
  // miss the last call's, when an exception comes between its return and that count.
  int ran_to() const { return ran_to_; }

  double time() const { return t_; }

  // `count` samples' plant steps with the held torques, no sample: `Plant.advance`, and the
  // plant's own cost (benchmarks).
  void advance_steps(int count) {
    std::optional<WithoutGil> unlocked;
    if (releases_gil_) unlocked.emplace();
    for (int s = 0; s < count; ++s) advance();
  }

  // The true wrenches of the last sample (6 per robot, world axes).
  void get_wrenches(const bp::object& wrenches) const {
    double* wd = array_data(wrenches, static_cast<Py_ssize_t>(wrenches_.size()), "wrenches");
    for (std::size_t j = 0; j < wrenches_.size(); ++j) wd[j] = wrenches_[j];
  }

  // Robot i's controller state: (qh, ph, DF, theta_hat) and the applied (qh, ph, DF), the time
  // of its last sample, the previous sample's Y and carry of (47) when it has one.
  void set_robot_state(int i, const bp::object& state, const bp::object& applied, double t_last,
                       const bp::object& previous_Y, const bp::object& previous_carry) {
    Law& law = laws_.at(i);
    copy_in(law.qh, state[0], "qh");
    copy_in(law.ph, state[1], "ph");
    copy_in(law.DF, state[2], "DF");
    copy_in(law.theta, state[3], "theta_hat");
    copy_in(law.applied_qh, applied[0], "applied qh");
    copy_in(law.applied_ph, applied[1], "applied ph");
    copy_in(law.applied_DF, applied[2], "applied DF");
    law.t_last = t_last;
    law.has_previous = !previous_Y.is_none();
    if (law.has_previous) {
      law.previous_Y = flat(previous_Y, law.n * law.p, "previous Y");
      law.previous_carry = flat(previous_carry, law.n, "previous carry");
    }
  }

  // Into arrays: qh, ph, DF, theta_hat, applied qh, ph, DF, z, dq_o, dq_r, Dp, Y, carry (the
  // last sample's terms); returns t_last.
  double get_robot_state(int i, const bp::object& out) const {
    const Law& law = laws_.at(i);
    const Vector* vectors[] = {&law.qh,         &law.ph,         &law.DF,   &law.theta,
                               &law.applied_qh, &law.applied_ph, &law.applied_DF, &law.last_z,
                               &law.last_dq_o,  &law.last_dq_r,  &law.last_Dp};
    int m = 0;
    for (const Vector* x : vectors) {
      double* d = array_data(out[m++], x->size(), "robot state");
      for (int j = 0; j < x->size(); ++j) d[j] = (*x)[j];
    }
    for (const std::vector<double>* x : {&law.previous_Y, &law.previous_carry}) {
      double* d = array_data(out[m++], static_cast<Py_ssize_t>(x->size()), "robot terms");
      for (std::size_t j = 0; j < x->size(); ++j) d[j] = (*x)[j];
    }
    return law.t_last;
  }

  int row_width() const {
    int width = 1 + 7 + 6 + 2 * static_cast<int>(sizes_.size());
    for (std::size_t i = 0; i < laws_.size(); ++i) {
      const Law& law = laws_[i];
      width += 8 * law.n + 12 + 2 * law.o + law.p;
    }
    return width;
  }

  double bound_squared_ = 0.0;  // DIVERGENCE_RESIDUAL squared

 protected:
  // The plant's part. `measure`: the true wrenches (wrenches_, 6 per robot, world axes) and the
  // robots' joint positions and velocities (robot_q_, robot_v_) at this state, with the held
  // torques; false when Python's loop must take the sample. `truth`: the log's object pose (xyz,
  // quaternion xyzw), velocity (linear, angular, world axes) and grasp residuals (positions,
  // then velocities) from row[at] on; it returns the squared position residuals. `hold`: held_
  // applied from now on. `advance`: `substeps_` plant steps; false when Python must say why.
  virtual bool measure() = 0;
  virtual double truth(double* row, int& at) = 0;
  virtual void hold() = 0;
  virtual bool advance() = 0;

  static void copy_in(Vector& x, const bp::object& array, const char* name) {
    const double* d = array_data(array, x.size(), name);
    for (int j = 0; j < x.size(); ++j) x[j] = d[j];
  }

  // Sample k at the current state: measure, every law, the held torques, the log row. False,
  // with nothing changed, when Python's loop must compute it.
  bool sample(int k) {
    const int m = static_cast<int>(sizes_.size());
    if (!measure()) return false;
    const double* normals = normals_ + (k - normals_first_) * draws_per_sample();
    for (int i = 0, start = 0, at = 0; i < m; start += sizes_[i], ++i) {  // `Sensors`
      double* reading = &readings_[start + 6 * i];
      for (int j = 0; j < sizes_[i]; ++j) {
        reading[j] = robot_q_[start + j];
        if (encoder_noise_ > 0) reading[j] = reading[j] + (0.0 + encoder_noise_ * normals[at++]);
        if (resolution_) reading[j] = std::nearbyint(reading[j] / resolution_) * resolution_;
      }
      for (int r = 0; r < 6; ++r) {
        reading[sizes_[i] + r] = wrenches_[6 * i + r];
        if (force_noise_ > 0)
          reading[sizes_[i] + r] = wrenches_[6 * i + r] + (0.0 + force_noise_ * normals[at++]);
      }
    }
    for (int i = 0, start = 0; i < m; start += sizes_[i], ++i) {  // `update`, all or none
      const double* reading = &readings_[start + 6 * i];
      double squares = 0.0;
      for (int j = 0; j < sizes_[i] + 6; ++j) squares += reading[j] * reading[j];
      if (!std::isfinite(squares)) return false;  // a MeasurementError
      if (!laws_[i].compute(reading, reading + sizes_[i], k, t_)) return false;
    }
    for (int i = 0, start = 0; i < m; start += sizes_[i], ++i)  // `set_torques`
      for (int j = 0; j < sizes_[i]; ++j) {
        double held = laws_[i].tau[j];
        if (saturates_) {
          held = held > bounds_[start + j] ? bounds_[start + j] : held;  // np.minimum
          held = held < -bounds_[start + j] ? -bounds_[start + j] : held;  // np.maximum
        }
        held_[start + j] = held;
      }
    if (!record(k)) return false;
    for (int i = 0; i < m; ++i) laws_[i].commit(t_);
    hold();
    return true;
  }

  // The log row of sample k (`_Recorder.record` with ground truth and applied torques); false
  // when Python's `_check` may find the run diverged (not finite; a residual near the bound).
  bool record(int k) {
    double* row = log_ + static_cast<Py_ssize_t>(k) * log_width_;
    int at = 0;
    row[at++] = t_;
    const double residuals = truth(row, at);
    for (std::size_t i = 0, start = 0; i < sizes_.size(); start += sizes_[i], ++i) {
      const Law& law = laws_[i];
      const int n = law.n;
      for (int j = 0; j < n; ++j) row[at++] = robot_q_[start + j];
      for (int j = 0; j < n; ++j) row[at++] = robot_v_[start + j];
      for (int j = 0; j < n; ++j) row[at++] = law.plan.q[k * n + j];
      for (int j = 0; j < n; ++j) row[at++] = law.tau[j];
      for (int j = 0; j < n; ++j) row[at++] = held_[start + j];
      for (int j = 0; j < 6; ++j) row[at++] = wrenches_[6 * i + j];
      for (int j = 0; j < 6; ++j) row[at++] = law.plan.wrench[6 * k + j];
      for (int j = 0; j < n; ++j) row[at++] = law.dq_r[j];
      for (int j = 0; j < n; ++j) row[at++] = law.dq_o[j];
      for (int j = 0; j < n; ++j) row[at++] = law.z[j];
      for (int j = 0; j < law.o; ++j) row[at++] = law.DF[j];  // the applied DF
      for (int j = 0; j < law.p; ++j) row[at++] = law.theta_next[j];
      for (int j = 0; j < law.o; ++j) row[at++] = law.Dp[j];
    }
    double squares = 0.0;
    for (int j = 0; j < at; ++j) squares += row[j] * row[j];
    // a run whose residuals come within 1 % of the bound is judged by Python's `_check`
    return std::isfinite(squares) && residuals < 0.98 * bound_squared_;
  }

  double dt_, t_ = 0.0;
  int substeps_, robot_dofs_ = 0, samples_ = 0, log_width_ = 0, ran_to_ = 0;
  double resolution_, encoder_noise_, force_noise_;
  bool saturates_ = false, releases_gil_ = true;
  std::vector<double> bounds_, wrenches_, held_, robot_q_, robot_v_, readings_;
  std::vector<int> sizes_;
  std::vector<Law> laws_;
  double* log_ = nullptr;
  const double* normals_ = nullptr;
  int normals_first_ = 0, normals_count_ = 0;
};

// ---------------------------------------------------------------------------------------------
// coop-pin's plant: `Plant`, `ClosedChainDynamics` and the integrators.

class Loop : public LoopCore {
 public:
  Loop(const bp::object& model, const bp::object& constraint_models, const bp::object& settings,
       const bp::object& friction, const bp::object& torque_bounds, const std::string& integrator,
       double dt, int substeps, int object_joint, const bp::object& robot_sizes,
       double resolution, double encoder_noise, double force_noise)
      : LoopCore(robot_sizes, torque_bounds, dt, substeps, resolution, encoder_noise,
                 force_noise),
        model_(extracted<Model>(model, "a pinocchio.Model")),
        constraint_models_(extracted<ConstraintModels>(constraint_models,
                                                       "a pinocchio.StdVec_RigidConstraintModel")),
        settings_(extracted<pin::ProximalSettings>(settings, "a pinocchio.ProximalSettings")),
        data_(model_), kinematics_(model_), rk4_(integrator == "rk4"), object_joint_(object_joint) {
    if (integrator != "rk4" && integrator != "euler")
      throw std::invalid_argument("integrator must be rk4 or euler");
    const int nv = model_.nv;
    for (const auto& cm : constraint_models_) constraint_datas_.emplace_back(cm);
    pin::initConstraintDynamics(model_, data_, constraint_models_, constraint_datas_);
    friction_ = flat(friction, nv, "friction");
    for (double f : friction_) has_friction_ = has_friction_ || f != 0.0;
    for (const auto& cm : constraint_models_)
      grasp_sizes_.push_back(cm.type == pin::CONTACT_6D ? 6 : 3);
    q_ = pin::neutral(model_);
    v_.setZero(nv);
    tau_.setZero(nv);
    tau_friction_.setZero(nv);
    for (int m = 0; m < 5; ++m) stage_[m].setZero(nv);
    q2_ = q3_ = q4_ = q_next_ = q_;
    for (Vector* y : {&y2_, &y3_, &y4_}) y->setZero(nv);
  }

  // State in and out (the Python objects' arrays, copied).
  void set_state(const bp::object& q, const bp::object& v, double t, const bp::object& tau) {
    const double* qd = array_data(q, model_.nq, "q");
    const double* vd = array_data(v, model_.nv, "v");
    const double* td = array_data(tau, model_.nv, "tau");
    for (int j = 0; j < model_.nq; ++j) q_[j] = qd[j];
    for (int j = 0; j < model_.nv; ++j) {
      v_[j] = vd[j];
      tau_[j] = td[j];
    }
    t_ = t;
    solved_here_ = false;
  }

  void get_state(const bp::object& q, const bp::object& v, const bp::object& tau,
                 const bp::object& wrenches) const {
    double* qd = array_data(q, model_.nq, "q");
    double* vd = array_data(v, model_.nv, "v");
    double* td = array_data(tau, model_.nv, "tau");
    double* wd = array_data(wrenches, static_cast<Py_ssize_t>(wrenches_.size()), "wrenches");
    for (int j = 0; j < model_.nq; ++j) qd[j] = q_[j];
    for (int j = 0; j < model_.nv; ++j) {
      vd[j] = v_[j];
      td[j] = tau_[j];
    }
    for (std::size_t j = 0; j < wrenches_.size(); ++j) wd[j] = wrenches_[j];
  }

 private:
  // `Plant.measure`: the true wrenches and residuals of this instant (data.lambda_c, the
  // constraint datas); the next step's first stage solves this state again.
  bool measure() override {
    acceleration(q_, v_);
    solved_here_ = true;
    std::fill(wrenches_.begin(), wrenches_.end(), 0.0);
    for (std::size_t i = 0, row = 0; i < grasp_sizes_.size(); ++i)
      for (int r = 0; r < grasp_sizes_[i]; ++r) wrenches_[6 * i + r] = data_.lambda_c[row++];
    for (int j = 0; j < robot_dofs_; ++j) {  // the robots' joints come first in q and v
      robot_q_[j] = q_[j];
      robot_v_[j] = v_[j];
    }
    return true;
  }

  void hold() override {
    for (int j = 0; j < robot_dofs_; ++j) tau_[j] = held_[j];
  }

  bool advance() override {
    for (int s = 0; s < substeps_; ++s) {
      step();
      t_ += dt_;
    }
    return true;
  }

  // The object's pose and velocity (`forwardKinematics`, then `getVelocity` in
  // LOCAL_WORLD_ALIGNED). The measurement's constraintDynamics computed them at this state as
  // forwardKinematics does for a root joint (oMi = jointPlacement * the joint's M; v = the
  // joint's own v, pinocchio/src/algorithm/{kinematics,constrained-dynamics}.hxx, pin 4.1).
  double truth(double* row, int& at) override {
    const bool root = model_.parents[object_joint_] == 0;
    if (!root) pin::forwardKinematics(model_, kinematics_, q_, v_);
    const auto& placement = root ? data_.oMi[object_joint_] : kinematics_.oMi[object_joint_];
    const Eigen::Quaterniond rotation(placement.rotation());
    for (int j = 0; j < 3; ++j) row[at++] = placement.translation()[j];
    for (int j = 0; j < 4; ++j) row[at++] = rotation.coeffs()[j];
    const pin::Motion local = root ? pin::Motion(data_.joints[object_joint_].v())
                                   : kinematics_.v[object_joint_];
    const Eigen::Vector3d linear = placement.rotation() * local.linear();
    const Eigen::Vector3d angular = placement.rotation() * local.angular();
    for (int j = 0; j < 3; ++j) row[at++] = linear[j];
    for (int j = 0; j < 3; ++j) row[at++] = angular[j];
    double residuals = 0.0;
    for (int kind = 0; kind < 2; ++kind)  // `ClosedChainDynamics.constraint_errors`
      for (std::size_t i = 0; i < grasp_sizes_.size(); ++i) {
        const auto& cd = constraint_datas_[i];
        const auto error = (kind == 0 ? cd.contact_placement_error : cd.contact_velocity_error)
                               .toVector();
        double s = 0.0;
        for (int j = 0; j < (grasp_sizes_[i] == 6 ? 6 : 3); ++j) s += error[j] * error[j];
        row[at++] = std::sqrt(s);
        if (kind == 0) residuals += s;
      }
    return residuals;
  }

  // The held torques less the viscous friction at v (`ClosedChainDynamics.acceleration`).
  const Vector& net_torques(const Vector& v) {
    if (!has_friction_) return tau_;
    for (int j = 0; j < model_.nv; ++j) tau_friction_[j] = tau_[j] - friction_[j] * v[j];
    return tau_friction_;
  }

  // Accelerations with the held torques (`ClosedChainDynamics.acceleration`): a, the grasp
  // wrenches in data.lambda_c and the constraint errors in the constraint datas.
  const Vector& acceleration(const Vector& q, const Vector& v) {
    return pin::constraintDynamics(model_, data_, q, v, net_torques(v), constraint_models_,
                                   constraint_datas_, settings_);
  }

  // `acceleration` at the state of the last call, with other torques: of `constraintDynamics`
  // only its proximal iterations run again (pinocchio/src/algorithm/constrained-dynamics.hxx,
  // pin 4.1, written as it is there), on the factorization and the right-hand side of the
  // last call, which depend on the state alone; the result is the full call's, bit for bit.
  const Vector& acceleration_again(const Vector& v) {
    const Vector& tau = net_torques(v);
    auto& chol = data_.constraint_chol;
    auto& solution = data_.primal_dual_contact_solution;
    const auto& rhs = data_.primal_rhs_contact;
    const Eigen::Index size = chol.constraintDim();
    const double mu = settings_.mu;
    int it = 0;
    data_.lambda_c_prox.setZero();
    solution.tail(model_.nv) = tau - data_.nle;
    if (size > 0) {
      for (; it < settings_.max_iter;) {
        it++;
        solution.head(size) = rhs + data_.lambda_c_prox * settings_.mu;
        solution.tail(model_.nv) = tau - data_.nle;
        chol.solveInPlace(solution);
        chol.getDelassusOperatorCholeskyExpression().applyOnTheRight(solution.head(size),
                                                                     data_.lambda_c);
        data_.lambda_c -= mu * solution.head(size) + rhs.head(size);
        settings_.absolute_residual = data_.lambda_c.lpNorm<Eigen::Infinity>();
        settings_.relative_residual =
            (solution.head(size) + data_.lambda_c_prox).lpNorm<Eigen::Infinity>();
        data_.lambda_c_prox = -solution.head(size);
        if (settings_.absolute_residual <= settings_.absolute_accuracy ||
            settings_.relative_residual <= settings_.relative_accuracy)
          break;
      }
    } else {
      chol.solveInPlace(solution);
      settings_.absolute_residual = 0;
      settings_.relative_residual = 0;
    }
    settings_.iter = it;
    data_.ddq = solution.tail(model_.nv);
    data_.lambda_c = -solution.head(size);
    return data_.ddq;
  }

  // The first stage's accelerations: the sample's measurement solved this state already.
  const Vector& first_acceleration() {
    const bool again = solved_here_;
    solved_here_ = false;
    return again ? acceleration_again(v_) : acceleration(q_, v_);
  }

  // One plant step of dt (`LieGroupRK4`, `SemiImplicitEuler`), the held torques.
  void step() {
    const int nv = model_.nv;
    const double h = dt_, half = 0.5 * dt_, c = h * h / 12.0;
    Vector &k1 = stage_[0], &k2 = stage_[1], &k3 = stage_[2], &k4 = stage_[3], &w = stage_[4];
    if (!rk4_) {  // y+ = y + dt f, q+ = q (+) dt v+
      const Vector& a = first_acceleration();
      for (int j = 0; j < nv; ++j) v_[j] = v_[j] + dt_ * a[j];
      for (int j = 0; j < nv; ++j) w[j] = dt_ * v_[j];
      pin::integrate(model_, q_, w, q_next_);
      q_.swap(q_next_);
      return;
    }
    k1 = first_acceleration();
    for (int j = 0; j < nv; ++j) w[j] = half * v_[j];
    pin::integrate(model_, q_, w, q2_);
    for (int j = 0; j < nv; ++j) y2_[j] = v_[j] + half * k1[j];
    k2 = acceleration(q2_, y2_);
    for (int j = 0; j < nv; ++j) w[j] = half * y2_[j];
    pin::integrate(model_, q_, w, q3_);
    for (int j = 0; j < nv; ++j) y3_[j] = v_[j] + half * k2[j];
    k3 = acceleration(q3_, y3_);
    for (int j = 0; j < nv; ++j) w[j] = h * y3_[j] - half * v_[j];
    pin::integrate(model_, q2_, w, q4_);
    for (int j = 0; j < nv; ++j) y4_[j] = v_[j] + h * k3[j];
    k4 = acceleration(q4_, y4_);
    for (int j = 0; j < nv; ++j) w[j] = half * v_[j] + c * ((k1[j] + k2[j]) - k3[j]);
    pin::integrate(model_, q_, w, q2_);
    for (int j = 0; j < nv; ++j) w[j] = half * v_[j] + c * ((k1[j] + k2[j]) + 3.0 * k3[j]);
    pin::integrate(model_, q2_, w, q_next_);
    q_.swap(q_next_);
    for (int j = 0; j < nv; ++j)
      v_[j] = v_[j] + (h / 6.0) * (k1[j] + k4[j]) + (h / 3.0) * (k2[j] + k3[j]);
  }

  const Model& model_;
  const ConstraintModels& constraint_models_;
  pin::ProximalSettings settings_;
  Data data_, kinematics_;
  ConstraintDatas constraint_datas_;
  bool rk4_, has_friction_ = false, solved_here_ = false;
  int object_joint_;
  std::vector<double> friction_;
  std::vector<int> grasp_sizes_;
  Vector q_, v_, tau_, tau_friction_, q2_, q3_, q4_, q_next_, y2_, y3_, y4_;
  Vector stage_[5];
};

#ifdef COOP_PIN_WITH_MUJOCO
// ---------------------------------------------------------------------------------------------
// MuJoCo's plant (`coop_pin.plant.mujoco.MujocoPlant`), on the Python plant's own mjModel and
// mjData: the state stays in them, as the Python loop leaves it. MuJoCo's functions are found by
// name in the library `import mujoco` loaded (`bind_mujoco`); the headers this was built with
// are that library's version, or it is not bound.

struct MujocoApi {
  void (**user_error)(const char*) = nullptr;  // MuJoCo's hooks (`mju_user_error`, `_warning`)
  void (**user_warning)(const char*) = nullptr;
  decltype(&mj_forward) forward = nullptr;
  decltype(&mj_step) step = nullptr;
  decltype(&mj_objectVelocity) object_velocity = nullptr;
  decltype(&mju_mulQuat) mul_quat = nullptr;
  decltype(&mju_negQuat) neg_quat = nullptr;
};
MujocoApi mujoco_api;

// MuJoCo's functions from the library at `path` (loaded already by `import mujoco`): its
// version (`mj_version`), bound only when it is mjVERSION_HEADER.
int bind_mujoco(const std::string& path) {
  void* library = dlopen(path.c_str(), RTLD_NOW | RTLD_NOLOAD);
  if (library == nullptr) throw std::runtime_error("MuJoCo's library is not loaded: " + path);
  auto symbol = [library](const char* name) {
    void* found = dlsym(library, name);
    if (found == nullptr) throw std::runtime_error(std::string("MuJoCo has no ") + name);
    return found;
  };
  const int version = reinterpret_cast<decltype(&mj_version)>(symbol("mj_version"))();
  if (version != mjVERSION_HEADER) return version;
  using Hook = void (**)(const char*);
  mujoco_api.user_error = reinterpret_cast<Hook>(symbol("mju_user_error"));
  mujoco_api.user_warning = reinterpret_cast<Hook>(symbol("mju_user_warning"));
  mujoco_api.forward = reinterpret_cast<decltype(&mj_forward)>(symbol("mj_forward"));
  mujoco_api.step = reinterpret_cast<decltype(&mj_step)>(symbol("mj_step"));
  mujoco_api.object_velocity =
      reinterpret_cast<decltype(&mj_objectVelocity)>(symbol("mj_objectVelocity"));
  mujoco_api.mul_quat = reinterpret_cast<decltype(&mju_mulQuat)>(symbol("mju_mulQuat"));
  mujoco_api.neg_quat = reinterpret_cast<decltype(&mju_negQuat)>(symbol("mju_negQuat"));
  return version;
}

// MuJoCo's errors and warnings while the compiled loop calls it: an error (MuJoCo's own hook
// would end the process) is thrown to Python as a RuntimeError, the run "failed" with its log;
// a warning is kept for `MujocoLoop.take_warnings` (the Python plant's hook would run Python
// inside mj_step). The hooks the process had are back after each call.
std::vector<std::string> mujoco_warnings;

void throw_mujoco_error(const char* message) {
  throw std::runtime_error(std::string("MuJoCo: ") + message);
}

void keep_mujoco_warning(const char* message) { mujoco_warnings.emplace_back(message); }

struct MujocoHooks {
  void (*error)(const char*) = *mujoco_api.user_error;
  void (*warning)(const char*) = *mujoco_api.user_warning;
  MujocoHooks() {
    *mujoco_api.user_error = throw_mujoco_error;
    *mujoco_api.user_warning = keep_mujoco_warning;
  }
  ~MujocoHooks() {
    *mujoco_api.user_error = error;
    *mujoco_api.user_warning = warning;
  }
};

template <class T>
T item(const bp::dict& layout, const char* key) {
  return bp::extract<T>(layout[key]);
}

class MujocoLoop : public LoopCore {
 public:
  // `layout`: the plant's MjModel and MjData, indices and settings (`MujocoPlant.loop_layout`).
  explicit MujocoLoop(const bp::dict& layout)
      : LoopCore(layout["robot_sizes"], layout["torque_bounds"], item<double>(layout, "dt"),
                 item<int>(layout, "substeps"), item<double>(layout, "resolution"),
                 item<double>(layout, "encoder_noise"), item<double>(layout, "force_noise")),
        model_(layout["model"]), data_(layout["data"]),  // kept alive while this reads them
        m_(reinterpret_cast<const mjModel*>(
            static_cast<std::uintptr_t>(bp::extract<std::uintptr_t>(model_.attr("_address"))))),
        d_(reinterpret_cast<mjData*>(
            static_cast<std::uintptr_t>(bp::extract<std::uintptr_t>(data_.attr("_address"))))) {
    if (mujoco_api.step == nullptr) throw std::runtime_error("MuJoCo is not bound");
    releases_gil_ = false;  // no other Python thread touches the plant's mjData meanwhile
    t_ = item<double>(layout, "t");
    fresh_ = item<bool>(layout, "fresh");
    qpos_ = int_list(layout["robot_qpos"]);
    dofs_ = int_list(layout["robot_dofs"]);
    arm_sites_ = int_list(layout["arm_sites"]);
    object_sites_ = int_list(layout["object_sites"]);
    efc_rows_ = int_list(layout["efc_rows"]);
    welds_ = int_list(layout["welds"]);
    torquescales_ = flat(layout["torquescales"], static_cast<Py_ssize_t>(welds_.size()),
                         "torquescales");
    root_body_ = item<int>(layout, "root_body");
    equality_rows_ = item<int>(layout, "equality_rows");
    if (static_cast<int>(qpos_.size()) != robot_dofs_ || dofs_.size() != qpos_.size() ||
        welds_.size() != sizes_.size())
      throw std::invalid_argument("the MuJoCo layout does not match the robots");
  }

  // Whether the last `run` stopped because MuJoCo found its state unstable (and reset it).
  bool unstable() const { return unstable_; }

  // MuJoCo's warnings since the last call, oldest first.
  bp::list take_warnings() {
    bp::list texts;
    for (const std::string& text : mujoco_warnings) texts.append(text);
    mujoco_warnings.clear();
    return texts;
  }

 private:
  // `MujocoPlant._forward` and `measure`: mj_forward at this state, then the grasps' wrenches.
  bool measure() override {
    if (!fresh_) {
      MujocoHooks hooks;
      mujoco_api.forward(m_, d_);
    }
    fresh_ = false;
    if (d_->ne != equality_rows_) return false;  // Python's `_forward` raises
    std::fill(wrenches_.begin(), wrenches_.end(), 0.0);
    for (std::size_t k = 0; k < efc_rows_.size(); ++k) {
      const double* force = d_->efc_force + efc_rows_[k];
      for (int r = 0; r < 3; ++r) wrenches_[6 * k + r] = force[r];
      if (welds_[k]) weld_moment(k, force + 3, &wrenches_[6 * k + 3]);
    }
    for (int j = 0; j < robot_dofs_; ++j) {
      robot_q_[j] = d_->qpos[qpos_[j]];
      robot_v_[j] = d_->qvel[dofs_[j]];
    }
    return true;
  }

  // A' lambda_rot, A = 0.5 s (w I - [u]x) R_object' (`MujocoPlant._weld_map`).
  void weld_moment(std::size_t k, const double* rotational, double* moment) const {
    const int arm = arm_sites_[k], object = object_sites_[k];
    double q_arm[4], q_object[4], q_relative[4];
    mujoco_api.mul_quat(q_arm, d_->xquat + 4 * m_->site_bodyid[arm], m_->site_quat + 4 * arm);
    mujoco_api.mul_quat(q_object, d_->xquat + 4 * m_->site_bodyid[object],
                        m_->site_quat + 4 * object);
    mujoco_api.neg_quat(q_object, q_object);
    mujoco_api.mul_quat(q_relative, q_object, q_arm);
    const double w = q_relative[0], *u = q_relative + 1, c = 0.5 * torquescales_[k];
    // B = c (w I - [u]x), A = B R', moment = A' lambda_rot: as the Python plant computes them,
    // each sum from 0.0 in index order (numpy's), so that the two are equal to the bit
    const double I[9] = {1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0};
    const double S[9] = {0.0, -u[2], u[1], u[2], 0.0, -u[0], -u[1], u[0], 0.0};
    double B[9], A[9];
    for (int i = 0; i < 9; ++i) B[i] = c * (w * I[i] - S[i]);
    const double* R = d_->site_xmat + 9 * object;  // row-major
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) {
        double sum = 0.0;
        for (int l = 0; l < 3; ++l) sum += B[3 * i + l] * R[3 * j + l];
        A[3 * i + j] = sum;
      }
    for (int j = 0; j < 3; ++j) {
      double sum = 0.0;
      for (int i = 0; i < 3; ++i) sum += A[3 * i + j] * rotational[i];
      moment[j] = sum;
    }
  }

  void hold() override {
    for (int j = 0; j < robot_dofs_; ++j) d_->qfrc_applied[dofs_[j]] = held_[j];
  }

  // `MujocoPlant.advance`: mj_step `substeps_` times; false when MuJoCo warned of a bad
  // position, velocity or acceleration (it reset its state): Python raises PlantDiverged.
  bool advance() override {
    const int watched[3] = {mjWARN_BADQPOS, mjWARN_BADQVEL, mjWARN_BADQACC};
    int before[3];
    for (int w = 0; w < 3; ++w) before[w] = d_->warning[watched[w]].number;
    MujocoHooks hooks;
    for (int s = 0; s < substeps_; ++s) {
      mujoco_api.step(m_, d_);
      t_ += dt_;
    }
    for (int w = 0; w < 3; ++w) unstable_ = unstable_ || d_->warning[watched[w]].number != before[w];
    return !unstable_;
  }

  // A site's or body's twist (`mj_objectVelocity`) as a pin::Motion (linear, angular).
  pin::Motion velocity_of(int type, int id, int local) const {
    double rotational_linear[6];
    MujocoHooks hooks;
    mujoco_api.object_velocity(m_, d_, type, id, rotational_linear, local);
    return pin::Motion(Eigen::Map<const Eigen::Vector3d>(rotational_linear + 3),
                       Eigen::Map<const Eigen::Vector3d>(rotational_linear));
  }

  pin::SE3 site_placement(int site) const {
    const Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>> R(d_->site_xmat + 9 * site);
    return pin::SE3(Eigen::Matrix3d(R), Eigen::Map<const Eigen::Vector3d>(d_->site_xpos + 3 * site));
  }

  // `MujocoPlant.ground_truth`: the root body's pose and twist, `constraint_residuals`.
  double truth(double* row, int& at) override {
    const double* position = d_->xpos + 3 * root_body_;
    const double* wxyz = d_->xquat + 4 * root_body_;
    for (int j = 0; j < 3; ++j) row[at++] = position[j];
    for (int j : {1, 2, 3, 0}) row[at++] = wxyz[j];
    const pin::Motion root = velocity_of(mjOBJ_BODY, root_body_, 0);
    for (int j = 0; j < 3; ++j) row[at++] = root.linear()[j];
    for (int j = 0; j < 3; ++j) row[at++] = root.angular()[j];
    const std::size_t m = efc_rows_.size();
    double residuals = 0.0;
    for (std::size_t k = 0; k < m; ++k) {
      const int arm = arm_sites_[k], object = object_sites_[k];
      const pin::Motion arm_twist = velocity_of(mjOBJ_SITE, arm, 1);
      const pin::Motion object_twist = velocity_of(mjOBJ_SITE, object, 1);
      double error[6], rate[6];  // each sum in index order, as the Python plant's
      int size = 6;
      if (welds_[k]) {
        const pin::SE3 relative = site_placement(arm).actInv(site_placement(object));
        const Eigen::Matrix<double, 6, 1> e = pin::log6(relative).toVector();
        const Eigen::Matrix<double, 6, 1> r = (arm_twist - relative.act(object_twist)).toVector();
        for (int j = 0; j < 6; ++j) error[j] = e[j], rate[j] = r[j];
      } else {
        size = 3;
        const double *R_arm = d_->site_xmat + 9 * arm, *R_object = d_->site_xmat + 9 * object;
        for (int j = 0; j < 3; ++j) {
          error[j] = d_->site_xpos[3 * arm + j] - d_->site_xpos[3 * object + j];
          double a = 0.0, b = 0.0;
          for (int l = 0; l < 3; ++l) {
            a += R_arm[3 * j + l] * arm_twist.linear()[l];
            b += R_object[3 * j + l] * object_twist.linear()[l];
          }
          rate[j] = a - b;
        }
      }
      double squares[2] = {0.0, 0.0};
      for (int j = 0; j < size; ++j) {
        squares[0] += error[j] * error[j];
        squares[1] += rate[j] * rate[j];
      }
      row[at + k] = std::sqrt(squares[0]);
      row[at + m + k] = std::sqrt(squares[1]);
      residuals += squares[0];
    }
    at += static_cast<int>(2 * m);
    return residuals;
  }

  bp::object model_, data_;  // the plant's MjModel and MjData
  const mjModel* m_;
  mjData* d_;
  bool fresh_ = false, unstable_ = false;
  std::vector<int> qpos_, dofs_, arm_sites_, object_sites_, efc_rows_, welds_;
  std::vector<double> torquescales_;
  int root_body_ = 0, equality_rows_ = 0;
};
#endif  // COOP_PIN_WITH_MUJOCO

// The mass matrix at each row of q (N x n) into out (N x n x n), as `pin.crba` returns it (its
// strict lower triangle filled from the upper): the log's V (`metrics.add_law_signals`).
void mass_matrices(const bp::object& model_object, const bp::object& q_rows, int count,
                   const bp::object& out) {
  const Model& model = extracted<Model>(model_object, "a pinocchio.Model");
  const int n = model.nv;
  if (model.nq != n) throw std::invalid_argument("mass_matrices: a model with nq == nv");
  const double* q = array_data(q_rows, static_cast<Py_ssize_t>(count) * n, "q rows");
  double* M = array_data(out, static_cast<Py_ssize_t>(count) * n * n, "mass matrices");
  Data data(model);
  Vector qk(n);
  WithoutGil unlocked;
  for (int k = 0; k < count; ++k) {
    for (int j = 0; j < n; ++j) qk[j] = q[k * n + j];
    pin::crba(model, data, qk, pin::Convention::LOCAL);
    data.M.triangularView<Eigen::StrictlyLower>() =
        data.M.transpose().triangularView<Eigen::StrictlyLower>();
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j) M[(static_cast<Py_ssize_t>(k) * n + i) * n + j] = data.M(i, j);
  }
}

}  // namespace

BOOST_PYTHON_MODULE(_compiled_loop) {
  if (_import_array() < 0) bp::throw_error_already_set();  // numpy's C API, for new arrays
  bp::def("mass_matrices", &mass_matrices);
  bp::class_<LawStep, boost::noncopyable>(
      "LawStep",
      bp::init<bp::object, bp::object, int, bp::object, bp::object, int, bp::object, bp::object,
               bp::object, bp::object, bp::object, bp::object, double, double>())
      .def("step", &LawStep::step);
  bp::scope().attr("PINOCCHIO_VERSION") = PINOCCHIO_VERSION;
  bp::class_<LoopCore, boost::noncopyable>("LoopCore", bp::no_init)
      .def("add_robot", &LoopCore::add_robot)
      .def("set_plan", &LoopCore::set_plan)
      .def("set_log", &LoopCore::set_log)
      .def("set_normals", &LoopCore::set_normals)
      .def("draws_per_sample", &LoopCore::draws_per_sample)
      .def("run", &LoopCore::run)
      .def("ran_to", &LoopCore::ran_to)
      .def("time", &LoopCore::time)
      .def("advance_steps", &LoopCore::advance_steps)
      .def("get_wrenches", &LoopCore::get_wrenches)
      .def("set_robot_state", &LoopCore::set_robot_state)
      .def("get_robot_state", &LoopCore::get_robot_state)
      .def("row_width", &LoopCore::row_width)
      .def_readwrite("bound_squared", &LoopCore::bound_squared_);
  bp::class_<Loop, bp::bases<LoopCore>, boost::noncopyable>(
      "Loop",
      bp::init<bp::object, bp::object, bp::object, bp::object, bp::object, std::string, double,
               int, int, bp::object, double, double, double>())
      .def("set_state", &Loop::set_state)
      .def("get_state", &Loop::get_state);
#ifdef COOP_PIN_WITH_MUJOCO
  bp::scope().attr("MUJOCO_VERSION") = mjVERSION_HEADER;  // the headers' (mj_version's form)
  bp::def("bind_mujoco", &bind_mujoco);
  bp::class_<MujocoLoop, bp::bases<LoopCore>, boost::noncopyable>("MujocoLoop",
                                                                  bp::init<bp::dict>())
      .def("unstable", &MujocoLoop::unstable)
      .def("take_warnings", &MujocoLoop::take_warnings);
#endif
}
