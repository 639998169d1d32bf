# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True
"""The vector algebra of one sample of the law, compiled (`coop_pin.control.sampled`).

The same products as `SampledLaw.step_numpy`, in the same order, as loops over raw arrays: the
observer map (10), (13), (24); the reference velocity (11) and acceleration (17) through a
Cholesky factor of G = J J'; the regressor's base columns, the adaptation increment (47), the
torque (22) and the observer momentum (25). Pinocchio's calls stay in Python, between the three
methods. Every array is float64 and C-contiguous (checked at each call, with its size); one
output buffer per sample holds every result (its layout: `LawKernel.layout`).
"""

cimport numpy as cnp
from libc.math cimport sqrt

cnp.import_array()


cdef inline double* _data(cnp.ndarray array, Py_ssize_t size, str name) except NULL:
    """The array's first entry, after checking dtype, layout and size."""
    if (
        cnp.PyArray_TYPE(array) != cnp.NPY_DOUBLE
        or not cnp.PyArray_IS_C_CONTIGUOUS(array)
        or cnp.PyArray_SIZE(array) != size
    ):
        raise ValueError(
            f"{name}: expected a C-contiguous float64 array of {size} entries, "
            f"got dtype {(<object> array).dtype}, shape {(<object> array).shape}"
        )
    return <double*> cnp.PyArray_DATA(array)


cdef int _cholesky(double* A, int n) noexcept nogil:
    """A = L L' in place (lower triangle, row-major n x n); 0, or the failing pivot (1-based)."""
    cdef int i, j, k
    cdef double s
    for j in range(n):
        s = A[j * n + j]
        for k in range(j):
            s -= A[j * n + k] * A[j * n + k]
        if not s > 0.0:
            return j + 1
        A[j * n + j] = sqrt(s)
        for i in range(j + 1, n):
            s = A[i * n + j]
            for k in range(j):
                s -= A[i * n + k] * A[j * n + k]
            A[i * n + j] = s / A[j * n + j]
    return 0


cdef void _cholesky_solve(const double* L, int n, double* x) noexcept nogil:
    """x <- (L L')^-1 x."""
    cdef int i, k
    cdef double s
    for i in range(n):
        s = x[i]
        for k in range(i):
            s -= L[i * n + k] * x[k]
        x[i] = s / L[i * n + i]
    for i in range(n - 1, -1, -1):
        s = x[i]
        for k in range(i + 1, n):
            s -= L[k * n + i] * x[k]
        x[i] = s / L[i * n + i]


cdef void _matvec(const double* A, const double* x, int rows, int cols, double* y) noexcept nogil:
    """y = A x (A row-major rows x cols)."""
    cdef int i, j
    cdef double s
    for i in range(rows):
        s = 0.0
        for j in range(cols):
            s += A[i * cols + j] * x[j]
        y[i] = s


cdef void _matvec_t(const double* A, const double* x, int rows, int cols, double* y) noexcept nogil:
    """y = A' x (A row-major rows x cols, y of cols entries)."""
    cdef int i, j
    for j in range(cols):
        y[j] = 0.0
    for i in range(rows):
        for j in range(cols):
            y[j] += A[i * cols + j] * x[i]


cdef class LawKernel:
    """Work buffers and constant maps of one robot's sampled law.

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

    cdef int n, o, p, pb, nf, _size
    cdef int z, dq_o, qh_next, a, c, ph_partial, Dp, dq_r, ddq_r_hat, force_error
    cdef int Y, carry, theta, tau, ph_next, DF_next
    cdef double k_f, dt
    cdef bint adapts
    cdef object _keep  # the arrays below point into these
    cdef dict _layout
    cdef long[::1] rows, base_columns
    cdef double[::1] A, S, beta, gamma, K, Gamma
    cdef double[::1] J, Jd, G, Mf, dq_o_used, u, v, e, rhs, sigma_now, increment

    def __init__(
        self, int n, int o, rows, base_columns, int full_columns, observer_map, sigma_map,
        beta, gamma, K, Gamma, double k_f, double dt,
    ):
        import numpy as np

        self.n, self.o, self.nf = n, o, full_columns
        self.pb = len(base_columns)
        self.p = self.pb + n
        self.k_f, self.dt = k_f, dt
        self.rows = np.ascontiguousarray(rows, dtype=np.int_)
        self.base_columns = np.ascontiguousarray(base_columns, dtype=np.int_)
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
        work = [o * n, o * n, o * o, n * n, n, o, n, o, n, n, self.p]
        (self.J, self.Jd, self.G, self.Mf, self.dq_o_used, self.u, self.v, self.e, self.rhs,
         self.sigma_now, self.increment) = [np.zeros(size) for size in work]
        self._keep = flat
        offset = 0
        sizes = {
            "z": n, "dq_o": n, "qh_next": n, "a": n, "c": n, "ph_partial": n, "Dp": o,
            "dq_r": n, "ddq_r_hat": n, "force_error": o, "Y": n * self.p, "carry": n,
            "theta": self.p, "tau": n, "ph_next": n, "DF_next": o,
        }
        starts = {}
        for name, size in sizes.items():
            starts[name] = offset
            offset += size
        self._size = offset
        self.z, self.dq_o, self.qh_next = starts["z"], starts["dq_o"], starts["qh_next"]
        self.a, self.c, self.ph_partial = starts["a"], starts["c"], starts["ph_partial"]
        self.Dp, self.dq_r, self.ddq_r_hat = starts["Dp"], starts["dq_r"], starts["ddq_r_hat"]
        self.force_error, self.Y, self.carry = starts["force_error"], starts["Y"], starts["carry"]
        self.theta, self.tau = starts["theta"], starts["tau"]
        self.ph_next, self.DF_next = starts["ph_next"], starts["DF_next"]
        self._layout = {name: slice(starts[name], starts[name] + size) for name, size in sizes.items()}

    @property
    def layout(self):
        """Name -> slice of the output buffer (`size` entries) that holds it."""
        return dict(self._layout)

    @property
    def size(self):
        """Entries of one sample's output buffer."""
        return self._size

    def observe(
        self, cnp.ndarray q, cnp.ndarray qh, cnp.ndarray ph, cnp.ndarray q_d, cnp.ndarray dq_d,
        cnp.ndarray ddq_d, cnp.ndarray out,
    ):
        """[z, dq_o, qh+, a, c, ph_partial] = A [q, qh, ph, q_d, dq_d, ddq_d] (10), (13), (24)."""
        cdef int n = self.n, r, k, j
        cdef const double* inputs[6]
        cdef double* y = _data(out, self._size, "out")
        cdef double s
        cdef const double* A = &self.A[0]
        inputs[0] = _data(q, n, "q")
        inputs[1] = _data(qh, n, "qh")
        inputs[2] = _data(ph, n, "ph")
        inputs[3] = _data(q_d, n, "q_d")
        inputs[4] = _data(dq_d, n, "dq_d")
        inputs[5] = _data(ddq_d, n, "ddq_d")
        for r in range(6 * n):
            s = 0.0
            for k in range(6):
                for j in range(n):
                    s += A[r * 6 * n + k * n + j] * inputs[k][j]
            y[r] = s

    def reference(
        self, cnp.ndarray J6, cnp.ndarray Jd6, cnp.ndarray position, cnp.ndarray position_d,
        cnp.ndarray rotation_log, cnp.ndarray dp_d, cnp.ndarray ddp_d, cnp.ndarray DF,
        cnp.ndarray force, cnp.ndarray force_d, cnp.ndarray dq_o, cnp.ndarray out,
    ):
        """Dp, dq_r (11), d(DF)/dt and ddq_r_hat (17) into `out`; 0, or potrf's info for J J'.

        J6, Jd6: the grasp frame's world-aligned Jacobian and its time variation (6 x n);
        position, position_d: grasp point and its target (world); rotation_log: log3(R R_d')
        (zeros for a point grasp); dq_o: the velocity the law uses (the observer's).
        """
        cdef int n = self.n, o = self.o, i, k, j, info
        cdef double* y = _data(out, self._size, "out")
        cdef const double* J6p = _data(J6, 6 * n, "J6")
        cdef const double* Jd6p = _data(Jd6, 6 * n, "Jd6")
        cdef const double* p = _data(position, 3, "position")
        cdef const double* pd = _data(position_d, 3, "position_d")
        cdef const double* lg = _data(rotation_log, 3, "rotation_log")
        cdef const double* dpd = _data(dp_d, o, "dp_d")
        cdef const double* ddpd = _data(ddp_d, o, "ddp_d")
        cdef const double* DFp = _data(DF, o, "DF")
        cdef const double* f = _data(force, o, "force")
        cdef const double* fd = _data(force_d, o, "force_d")
        cdef const double* dqo = _data(dq_o, n, "dq_o")
        cdef double* J = &self.J[0]
        cdef double* Jd = &self.Jd[0]
        cdef double* G = &self.G[0]
        cdef double* u = &self.u[0]
        cdef double* v = &self.v[0]
        cdef double* e = &self.e[0]
        cdef double* Dp = y + self.Dp
        cdef double* a = y + self.a
        cdef double* dq_r = y + self.dq_r
        cdef double* fe = y + self.force_error
        cdef double* ddq = y + self.ddq_r_hat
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
            self.dq_o_used[j] = dqo[j]
        for i in range(o):  # G = J J'
            for k in range(o):
                s = 0.0
                for j in range(n):
                    s += J[i * n + j] * J[k * n + j]
                G[i * o + k] = s
        info = _cholesky(G, o)
        if info:
            return info
        for i in range(o):  # u = G^-1 (b - J a), b = dp_d - beta Dp + gamma DF
            s = dpd[i]
            for k in range(o):
                s += gamma[i * o + k] * DFp[k] - beta[i * o + k] * Dp[k]
            for j in range(n):
                s -= J[i * n + j] * a[j]
            u[i] = s
        _cholesky_solve(G, o, u)
        _matvec_t(J, u, o, n, dq_r)  # (11): dq_r = a + J' u
        _matvec_t(Jd, u, o, n, v)  # v = c + Jdot' u
        for j in range(n):
            dq_r[j] += a[j]
            v[j] += y[self.c + j]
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
        _cholesky_solve(G, o, e)
        _matvec_t(J, e, o, n, ddq)  # (17): ddq_r_hat = v - J' G^-1 e
        for j in range(n):
            ddq[j] = v[j] - ddq[j]
        return 0

    def torque(
        self, cnp.ndarray regressor_full, cnp.ndarray M, cnp.ndarray q, cnp.ndarray DF,
        cnp.ndarray force_d, cnp.ndarray theta_hat, previous_Y, previous_carry,
        cnp.ndarray out,
    ):
        """Y, the carry of (47), theta_hat (47), tau (22), ph+ (25), DF+ (15) into `out`.

        regressor_full: Pinocchio's joint torque regressor at (q, dq_r, 0) (n x full_columns);
        M: the mass matrix at q; previous_Y, previous_carry: the last sample's (None at the
        first sample). Returns 0, or potrf's info for M.
        """
        cdef int n = self.n, o = self.o, p = self.p, pb = self.pb, nf = self.nf, i, j, k, info
        cdef double* y = _data(out, self._size, "out")
        cdef const double* full = _data(regressor_full, n * nf, "regressor_full")
        cdef const double* Mp = _data(M, n * n, "M")
        cdef const double* qp = _data(q, n, "q")
        cdef const double* DFp = _data(DF, o, "DF")
        cdef const double* fd = _data(force_d, o, "force_d")
        cdef const double* th0 = _data(theta_hat, p, "theta_hat")
        cdef const double* Yprev = NULL
        cdef const double* carry_prev = NULL
        cdef double* Y = y + self.Y
        cdef double* theta = y + self.theta
        cdef double* tau = y + self.tau
        cdef double* dq_r = y + self.dq_r
        cdef double* ddq = y + self.ddq_r_hat
        cdef double* fe = y + self.force_error
        cdef double* z = y + self.z
        cdef double* J = &self.J[0]
        cdef double* Mf = &self.Mf[0]
        cdef double* rhs = &self.rhs[0]
        cdef double* sig = &self.sigma_now[0]
        cdef double* inc = &self.increment[0]
        cdef const double* S = &self.S[0]
        cdef const double* Gamma = &self.Gamma[0]
        cdef const double* K = &self.K[0]
        cdef const double* dqo = &self.dq_o_used[0]
        cdef const double* parts[3]
        cdef double s
        if previous_Y is not None:
            Yprev = _data(previous_Y, n * p, "previous_Y")
            carry_prev = _data(previous_carry, n, "previous_carry")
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
                y[self.carry + i - n] = s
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
        info = _cholesky(Mf, n)
        if info:
            return info
        _matvec_t(J, &self.u[0], o, n, rhs)
        _cholesky_solve(Mf, n, rhs)  # M^-1 J' (fe + k_f DF)
        for j in range(n):  # (25)
            y[self.ph_next + j] = y[self.ph_partial + j] + self.dt * (ddq[j] + rhs[j])
        for i in range(o):  # (15)
            y[self.DF_next + i] = DFp[i] + self.dt * fe[i]
        return 0
