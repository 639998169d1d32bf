# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True
"""The vector algebra of one sample of the law, compiled (`coop_pin.control.sampled`).

The same products as `SampledLaw.step_numpy`, in the same order, as loops over raw arrays: the
observer map (10), (13), (24); the reference velocity (11) and acceleration (17) through a
Cholesky factor of G = J J' (written out: the matrices are one robot's, a few rows); the
regressor's base columns, the adaptation increment (47), the torque (22) and the observer
momentum (25). Pinocchio's calls stay in Python, between the three methods. Every array is
float64 and C-contiguous (checked at each call, with its size); every result is a new array (a
sample's terms stay valid after the next sample).
"""

cimport numpy as cnp
from coop_pin._arrays cimport checked_data, new_vector
from coop_pin._dense cimport cholesky, cholesky_solve

from coop_pin.control.projector import SingularConstraint

cnp.import_array()


cdef inline double* _at(cnp.ndarray array):
    return <double*> cnp.PyArray_DATA(array)


cdef int _spd_solve(double* A, int n, double* x) noexcept nogil:
    """x <- A^-1 x for symmetric positive definite A (overwritten by its factor); 0 or info."""
    cdef int info = cholesky(A, n)
    if info == 0:
        cholesky_solve(A, n, x)
    return info


cdef void _matvec_t(const double* A, const double* x, int rows, int cols, double* y) noexcept nogil:
    """y = A' x (A row-major rows x cols, y of cols entries)."""
    cdef int i, j
    for j in range(cols):
        y[j] = 0.0
    for i in range(rows):
        for j in range(cols):
            y[j] += A[i * cols + j] * x[i]


cdef class LawKernel:
    """Work buffers and constant maps of one robot's sampled law; one sample is three calls.

    `observe` -> dq_o; (Pinocchio: J, Jdot(dq_o), placement) `reference` -> dq_r; (Pinocchio:
    regressor at dq_r, M) `torque` -> the torque, the states one period later and the terms.

    Args:
        n, o: Joints and task axes.
        rows: The task axes' rows of a world-aligned 6D Jacobian (o entries).
        base_columns: The base-parameter columns of Pinocchio's full regressor (p - n entries).
        full_columns: Columns of Pinocchio's full regressor (10 per body).
        observer_map: `_observer_map` (6n x 6n).
        sigma_map: `_sigma_map` (2n x 3n).
        beta, gamma: Constraint-position and force-integral gains (o x o).
        K: Damping gain (n x n).
        Gamma: Adaptation gain (p x p).
        k_f: Force-integral gain.
        dt: Control period [s].
    """

    cdef int n, o, p, pb, nf
    cdef double k_f, dt
    cdef bint adapts
    cdef Py_ssize_t[::1] rows, base_columns
    cdef double[::1] A, S, beta, gamma, K, Gamma
    cdef double[::1] J, Jd, G, Mf, dq_o, u, v, e, rhs, sigma_now, increment
    cdef double[::1] a, c, ph_partial, ddq_r_hat, force_error
    # this sample's results so far (new arrays each sample)
    cdef cnp.ndarray z_, qh_next_, Dp_, dq_r_

    def __init__(
        self, int n, int o, rows, base_columns, int full_columns, observer_map, sigma_map,
        beta, gamma, K, Gamma, double k_f, double dt,
    ):
        import numpy as np

        self.n, self.o, self.nf = n, o, full_columns
        self.pb = len(base_columns)
        self.p = self.pb + n
        self.k_f, self.dt = k_f, dt
        self.rows = np.ascontiguousarray(rows, dtype=np.intp)
        self.base_columns = np.ascontiguousarray(base_columns, dtype=np.intp)
        if self.rows.shape[0] != o or np.any(np.asarray(self.rows) > 5):
            raise ValueError(f"rows must be {o} task rows of a 6D Jacobian, got {rows}")
        constants = [observer_map, sigma_map, beta, gamma, K, Gamma]
        shapes = [(6 * n, 6 * n), (2 * n, 3 * n), (o, o), (o, o), (n, n), (self.p, self.p)]
        flat = []
        for matrix, shape in zip(constants, shapes):
            matrix = np.asarray(matrix, dtype=float)
            if matrix.shape != shape:
                raise ValueError(f"a map of the law has shape {matrix.shape}, expected {shape}")
            flat.append(np.ascontiguousarray(matrix).ravel())
        self.A, self.S, self.beta, self.gamma, self.K, self.Gamma = flat
        self.adapts = bool(np.any(self.Gamma))
        work = [o * n, o * n, o * o, n * n, n, o, n, o, n, n, self.p, n, n, n, n, o]
        (self.J, self.Jd, self.G, self.Mf, self.dq_o, self.u, self.v, self.e, self.rhs,
         self.sigma_now, self.increment, self.a, self.c, self.ph_partial, self.ddq_r_hat,
         self.force_error) = [np.zeros(size) for size in work]

    def observe(
        self, cnp.ndarray q, cnp.ndarray qh, cnp.ndarray ph, cnp.ndarray q_d, cnp.ndarray dq_d,
        cnp.ndarray ddq_d,
    ):
        """The observer's dq_o (13); keeps z (10), qh+ (24), a (11), c (17) and ph's part (25).

        [z, dq_o, qh+, a, c, ph + dt l Lambda z] = A [q, qh, ph, q_d, dq_d, ddq_d].
        """
        cdef int n = self.n, r, k, j
        cdef const double* inputs[6]
        cdef double* outputs[6]
        cdef double s
        cdef const double* A = &self.A[0]
        cdef cnp.ndarray z = new_vector(n), dq_o = new_vector(n), qh_next = new_vector(n)
        inputs[0] = checked_data(q, n, "q")
        inputs[1] = checked_data(qh, n, "qh")
        inputs[2] = checked_data(ph, n, "ph")
        inputs[3] = checked_data(q_d, n, "q_d")
        inputs[4] = checked_data(dq_d, n, "dq_d")
        inputs[5] = checked_data(ddq_d, n, "ddq_d")
        outputs[0], outputs[1], outputs[2] = _at(z), _at(dq_o), _at(qh_next)
        outputs[3], outputs[4], outputs[5] = &self.a[0], &self.c[0], &self.ph_partial[0]
        for r in range(6 * n):
            s = 0.0
            for k in range(6):
                for j in range(n):
                    s += A[r * 6 * n + k * n + j] * inputs[k][j]
            outputs[r // n][r % n] = s
        self.z_, self.qh_next_ = z, qh_next
        return dq_o

    def relative_rotation(self, double[:, :] R, double[:, :] R_d):
        """R R_d' (3 x 3, a new array): the rotation whose log3 is the task's rotation error.

        R may be a view of Pinocchio's column-major placement (any strides are read).
        """
        if R.shape[0] != 3 or R.shape[1] != 3 or R_d.shape[0] != 3 or R_d.shape[1] != 3:
            raise ValueError("relative_rotation needs two 3 x 3 rotations")
        cdef cnp.npy_intp dims[2]
        dims[0], dims[1] = 3, 3
        cdef cnp.ndarray out = cnp.PyArray_EMPTY(2, dims, cnp.NPY_DOUBLE, 0)
        cdef double* o = _at(out)
        cdef int i, j
        for i in range(3):
            for j in range(3):
                o[3 * i + j] = R[i, 0] * R_d[j, 0] + R[i, 1] * R_d[j, 1] + R[i, 2] * R_d[j, 2]
        return out

    def reference(
        self, cnp.ndarray J6, cnp.ndarray Jd6, cnp.ndarray position, cnp.ndarray position_d,
        cnp.ndarray rotation_log, cnp.ndarray dp_d, cnp.ndarray ddp_d, cnp.ndarray DF,
        cnp.ndarray force, cnp.ndarray force_d, cnp.ndarray dq_o,
    ):
        """dq_r (11); keeps Dp, ddq_r_hat (17) and the force error (15).

        J6, Jd6: the grasp frame's world-aligned Jacobian and its time variation (6 x n);
        position, position_d: grasp point and its target (world); rotation_log: log3(R R_d')
        (zeros for a point grasp); dq_o: the velocity the law uses (the observer's).

        Raises:
            SingularConstraint: J J' is not positive definite.
        """
        cdef int n = self.n, o = self.o, i, k, j, info
        cdef const double* J6p = checked_data(J6, 6 * n, "J6")
        cdef const double* Jd6p = checked_data(Jd6, 6 * n, "Jd6")
        cdef const double* p = checked_data(position, 3, "position")
        cdef const double* pd = checked_data(position_d, 3, "position_d")
        cdef const double* lg = checked_data(rotation_log, 3, "rotation_log")
        cdef const double* dpd = checked_data(dp_d, o, "dp_d")
        cdef const double* ddpd = checked_data(ddp_d, o, "ddp_d")
        cdef const double* DFp = checked_data(DF, o, "DF")
        cdef const double* f = checked_data(force, o, "force")
        cdef const double* fd = checked_data(force_d, o, "force_d")
        cdef const double* dqo = checked_data(dq_o, n, "dq_o")
        cdef cnp.ndarray Dp_array = new_vector(o), dq_r_array = new_vector(n)
        cdef double* Dp = _at(Dp_array)
        cdef double* dq_r = _at(dq_r_array)
        cdef double* J = &self.J[0]
        cdef double* Jd = &self.Jd[0]
        cdef double* G = &self.G[0]
        cdef double* u = &self.u[0]
        cdef double* v = &self.v[0]
        cdef double* e = &self.e[0]
        cdef double* a = &self.a[0]
        cdef double* fe = &self.force_error[0]
        cdef double* ddq = &self.ddq_r_hat[0]
        cdef const double* beta = &self.beta[0]
        cdef const double* gamma = &self.gamma[0]
        cdef double s
        cdef double error6[6]
        for k in range(3):
            error6[k] = p[k] - pd[k]
            error6[3 + k] = lg[k]
        for i in range(o):
            for j in range(n):
                J[i * n + j] = J6p[self.rows[i] * n + j]
                Jd[i * n + j] = Jd6p[self.rows[i] * n + j]
            Dp[i] = error6[self.rows[i]]
        for j in range(n):
            self.dq_o[j] = dqo[j]
        for i in range(o):  # G = J J'
            for k in range(o):
                s = 0.0
                for j in range(n):
                    s += J[i * n + j] * J[k * n + j]
                G[i * o + k] = s
        info = cholesky(G, o)
        if info:
            raise SingularConstraint(f"J J' is not positive definite (potrf info {info})")
        for i in range(o):  # u = G^-1 (b - J a), b = dp_d - beta Dp + gamma DF
            s = dpd[i]
            for k in range(o):
                s += gamma[i * o + k] * DFp[k] - beta[i * o + k] * Dp[k]
            for j in range(n):
                s -= J[i * n + j] * a[j]
            u[i] = s
        cholesky_solve(G, o, u)
        _matvec_t(J, u, o, n, dq_r)  # (11): dq_r = a + J' u
        _matvec_t(Jd, u, o, n, v)  # v = c + Jdot' u
        for j in range(n):
            dq_r[j] += a[j]
            v[j] += self.c[j]
        for i in range(o):
            fe[i] = f[i] - fd[i]
        for i in range(o):  # e = Jdot dq_r + J v - ddp_d + beta (J dq_o - dp_d) - gamma fe
            s = -ddpd[i]
            for j in range(n):
                s += Jd[i * n + j] * dq_r[j] + J[i * n + j] * v[j]
            for k in range(o):
                s -= gamma[i * o + k] * fe[k]
            e[i] = s
        for k in range(o):
            s = -dpd[k]
            for j in range(n):
                s += J[k * n + j] * dqo[j]
            for i in range(o):
                e[i] += beta[i * o + k] * s
        cholesky_solve(G, o, e)
        _matvec_t(J, e, o, n, ddq)  # (17): ddq_r_hat = v - J' G^-1 e
        for j in range(n):
            ddq[j] = v[j] - ddq[j]
        self.Dp_, self.dq_r_ = Dp_array, dq_r_array
        return dq_r_array

    def torque(
        self, cnp.ndarray regressor_full, cnp.ndarray M, cnp.ndarray q, cnp.ndarray DF,
        cnp.ndarray force_d, cnp.ndarray theta_hat, previous,
    ):
        """The torque (22), theta_hat after (47), the states one period later, the terms.

        regressor_full: Pinocchio's joint torque regressor at (q, dq_r, 0) (n x full_columns);
        M: the mass matrix at q; previous: the last sample's terms (`Y`, `carry`), or None.

        Returns:
            (tau, theta_hat, qh+, ph+ (25), DF+ (15), z, Dp, Y, carry of (47)).

        Raises:
            SingularConstraint: M is not positive definite.
        """
        cdef int n = self.n, o = self.o, p = self.p, pb = self.pb, nf = self.nf, i, j, k, info
        cdef const double* full = checked_data(regressor_full, n * nf, "regressor_full")
        cdef const double* Mp = checked_data(M, n * n, "M")
        cdef const double* qp = checked_data(q, n, "q")
        cdef const double* DFp = checked_data(DF, o, "DF")
        cdef const double* fd = checked_data(force_d, o, "force_d")
        cdef const double* th0 = checked_data(theta_hat, p, "theta_hat")
        cdef const double* Yprev = NULL
        cdef const double* carry_prev = NULL
        cdef cnp.npy_intp dims[2]
        dims[0], dims[1] = n, p
        cdef cnp.ndarray Y_array = cnp.PyArray_EMPTY(2, dims, cnp.NPY_DOUBLE, 0)
        cdef cnp.ndarray carry_array = new_vector(n), theta_array = new_vector(p), tau_array = new_vector(n)
        cdef cnp.ndarray ph_next_array = new_vector(n), DF_next_array = new_vector(o)
        cdef double* Y = _at(Y_array)
        cdef double* carry = _at(carry_array)
        cdef double* theta = _at(theta_array)
        cdef double* tau = _at(tau_array)
        cdef double* dq_r = _at(self.dq_r_)
        cdef const double* z = _at(self.z_)
        cdef double* ddq = &self.ddq_r_hat[0]
        cdef double* fe = &self.force_error[0]
        cdef double* J = &self.J[0]
        cdef double* Mf = &self.Mf[0]
        cdef double* rhs = &self.rhs[0]
        cdef double* sig = &self.sigma_now[0]
        cdef double* inc = &self.increment[0]
        cdef const double* S = &self.S[0]
        cdef const double* Gamma = &self.Gamma[0]
        cdef const double* K = &self.K[0]
        cdef const double* dqo = &self.dq_o[0]
        cdef const double* parts[3]
        cdef double s
        if previous is not None:
            Yprev = checked_data(previous.Y, n * p, "previous.Y")
            carry_prev = checked_data(previous.carry, n, "previous.carry")
        for i in range(n):  # Y = [full regressor's base columns, diag(dq_r)]
            for j in range(pb):
                Y[i * p + j] = full[i * nf + self.base_columns[j]]
            for j in range(n):
                Y[i * p + pb + j] = dq_r[i] if i == j else 0.0
        parts[0], parts[1], parts[2] = qp, z, dq_r
        for i in range(2 * n):  # sigma = S [q, z, dq_r]: this sample's part, then the carry
            s = 0.0
            for k in range(3):
                for j in range(n):
                    s += S[i * 3 * n + k * n + j] * parts[k][j]
            if i < n:
                sig[i] = s
            else:
                carry[i - n] = s
        for j in range(p):
            theta[j] = th0[j]
        if self.adapts and Yprev != NULL:  # (47): thh -= Gamma Y_{k-1}' (sigma_k - sigma_{k-1})
            for i in range(n):
                sig[i] += carry_prev[i]
            _matvec_t(Yprev, sig, n, p, inc)
            for i in range(p):
                s = 0.0
                for k in range(p):
                    s += Gamma[i * p + k] * inc[k]
                theta[i] -= s
        for i in range(o):  # the two force terms: f_d - k_f DF (22) and fe + k_f DF (25)
            self.e[i] = fd[i] - self.k_f * DFp[i]
            self.u[i] = fe[i] + self.k_f * DFp[i]
        _matvec_t(J, &self.e[0], o, n, rhs)
        for i in range(n):  # (22): tau = M ddq_r_hat + Y theta + K (dq_r - dq_o) - J' (f_d - k_f DF)
            s = -rhs[i]
            for j in range(n):
                s += Mp[i * n + j] * ddq[j] + K[i * n + j] * (dq_r[j] - dqo[j])
            for j in range(p):
                s += Y[i * p + j] * theta[j]
            tau[i] = s
        for j in range(n * n):
            Mf[j] = Mp[j]
        _matvec_t(J, &self.u[0], o, n, rhs)
        info = _spd_solve(Mf, n, rhs)  # M^-1 J' (fe + k_f DF)
        if info:
            raise SingularConstraint(f"the mass matrix is not positive definite (info {info})")
        cdef double* ph_next = _at(ph_next_array)
        cdef double* DF_next = _at(DF_next_array)
        for j in range(n):  # (25)
            ph_next[j] = self.ph_partial[j] + self.dt * (ddq[j] + rhs[j])
        for i in range(o):  # (15)
            DF_next[i] = DFp[i] + self.dt * fe[i]
        return (
            tau_array, theta_array, self.qh_next_, ph_next_array, DF_next_array, self.z_,
            self.Dp_, Y_array, carry_array,
        )
