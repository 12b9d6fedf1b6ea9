/* regdyn: the multi-arm plant of runtime/sim/multi.py (ArmsAndObject.step) in C.
 *
 * Not generated: a fixed source of the runtime, compiled on first use into the regdyn cache by
 * runtime/sim/multi_c.py. It integrates K arms, one rigid object (4.12) and the compliant
 * grasps by RK4 over the stacked state, operation for operation as ArmsAndObject.step: each
 * arm's forward dynamics, tool pose and Jacobian are the arm's generated <robot>_qdd_eval,
 * <robot>_fk_eval and <robot>_J_eval (function pointers into its dynamics library), called with
 * the plant's TRUE theta. The object's orientation is stored as R; each RK4 step starts from its
 * quaternion (R -> q as _R_to_quat) and ends with R of the renormalized quaternion, as in Python.
 * No FMA contraction, so the rounding follows NumPy's closely.
 */
#include <math.h>
#include <string.h>

#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC optimize("fp-contract=off")
#endif
#if defined(__clang__)
#pragma clang fp contract(off)
#endif

#define RD_KMAX 8
#define RD_NMAX 32

typedef int (*rd_fd_fn)(const double* q, const double* qd, const double* tau, const double* theta,
                        double* qdd);
typedef int (*rd_kin_fn)(const double* q, double* out);

/* The system: K arms with n[k] joints; fd/fk/J the generated functions; theta[k] the plant's
 * theta; base[k] (16, row-major 4x4 world pose of the base); grasp[k] = placement (16,
 * row-major 4x4 in the object frame), k_lin, d_lin, k_rot, d_rot; obj = mass, I (3), g (3). */
typedef struct {
  int K;
  const int* n;
  void* const* fd;
  void* const* fk;
  void* const* J;
  const double* const* theta;
  const double* base;
  const double* grasp;
  const double* obj;
} rd_sys;

static void cross3(const double* a, const double* b, double* c) {
  c[0] = a[1] * b[2] - a[2] * b[1];
  c[1] = a[2] * b[0] - a[0] * b[2];
  c[2] = a[0] * b[1] - a[1] * b[0];
}

/* y = A x for A (3, 3) row-major; transposed: y = A^T x */
static void mv3(const double* A, const double* x, double* y, int transposed) {
  int i;
  for (i = 0; i < 3; ++i)
    y[i] = transposed ? A[i] * x[0] + A[3 + i] * x[1] + A[6 + i] * x[2]
                      : A[3 * i] * x[0] + A[3 * i + 1] * x[1] + A[3 * i + 2] * x[2];
}

/* C = A B (3, 3 row-major); ta: A transposed */
static void mm3(const double* A, const double* B, double* C, int ta) {
  int i, j;
  for (i = 0; i < 3; ++i)
    for (j = 0; j < 3; ++j) {
      double a0 = ta ? A[i] : A[3 * i], a1 = ta ? A[3 + i] : A[3 * i + 1],
             a2 = ta ? A[6 + i] : A[3 * i + 2];
      C[3 * i + j] = a0 * B[j] + a1 * B[3 + j] + a2 * B[6 + j];
    }
}

static void quat_to_R(const double* qt, double* R) {
  double w = qt[0], x = qt[1], y = qt[2], z = qt[3];
  R[0] = 1 - 2 * (y * y + z * z);
  R[1] = 2 * (x * y - w * z);
  R[2] = 2 * (x * z + w * y);
  R[3] = 2 * (x * y + w * z);
  R[4] = 1 - 2 * (x * x + z * z);
  R[5] = 2 * (y * z - w * x);
  R[6] = 2 * (x * z - w * y);
  R[7] = 2 * (y * z + w * x);
  R[8] = 1 - 2 * (x * x + y * y);
}

static double nonneg(double v) { return v > 0.0 ? v : 0.0; }

static double qnorm(const double* q) {
  return sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
}

static void R_to_quat(const double* R, double* q) {
  double s;
  int i;
  q[0] = sqrt(nonneg(1.0 + R[0] + R[4] + R[8])) / 2.0;
  q[1] = copysign(sqrt(nonneg(1.0 + R[0] - R[4] - R[8])) / 2.0, R[7] - R[5]);
  q[2] = copysign(sqrt(nonneg(1.0 - R[0] + R[4] - R[8])) / 2.0, R[2] - R[6]);
  q[3] = copysign(sqrt(nonneg(1.0 - R[0] - R[4] + R[8])) / 2.0, R[3] - R[1]);
  s = qnorm(q);
  for (i = 0; i < 4; ++i) q[i] = q[i] / s;
}

/* rotation vector of R (3, 3), as regdyn.runtime.control.task.rotation_vector */
static void log3(const double* R, double* v) {
  double c = (R[0] + R[4] + R[8] - 1.0) / 2.0, a, f;
  int i;
  c = c < -1.0 ? -1.0 : (c > 1.0 ? 1.0 : c);
  a = acos(c);
  v[0] = R[7] - R[5];
  v[1] = R[2] - R[6];
  v[2] = R[3] - R[1];
  f = a < 1e-12 ? 0.5 : a / (2.0 * sin(a));
  for (i = 0; i < 3; ++i) v[i] = f * v[i];
}

/* x = A^-1 b for A (3, 3) row-major, Gaussian elimination with partial pivoting */
static int solve3(const double* A0, const double* b0, double* x) {
  double A[9], b[3];
  int i, j, k;
  memcpy(A, A0, sizeof A);
  memcpy(b, b0, sizeof b);
  for (k = 0; k < 3; ++k) {
    int p = k;
    for (i = k + 1; i < 3; ++i)
      if (fabs(A[3 * i + k]) > fabs(A[3 * p + k])) p = i;
    if (A[3 * p + k] == 0.0) return 1;
    if (p != k) {
      double t;
      for (j = 0; j < 3; ++j) {
        t = A[3 * k + j];
        A[3 * k + j] = A[3 * p + j];
        A[3 * p + j] = t;
      }
      t = b[k];
      b[k] = b[p];
      b[p] = t;
    }
    for (i = k + 1; i < 3; ++i) {
      double l = A[3 * i + k] / A[3 * k + k];
      for (j = k; j < 3; ++j) A[3 * i + j] -= l * A[3 * k + j];
      b[i] -= l * b[k];
    }
  }
  for (i = 2; i >= 0; --i) {
    double s = b[i];
    for (j = i + 1; j < 3; ++j) s -= A[3 * i + j] * x[j];
    x[i] = s / A[3 * i + i];
  }
  return 0;
}

/* the stacked state: per arm q (n_k), qd (n_k); then p (3), quat (4), v (3), w (3) */
static int size_of(const rd_sys* S) {
  int k, s = 13;
  for (k = 0; k < S->K; ++k) s += 2 * S->n[k];
  return s;
}

/* ArmsAndObject._accelerations at state s (per arm q, qd; then p, -, v, w as the stacked state)
 * with the object's rotation R: ds's arm entries (qd, qdd), its p entries v, its v entries the
 * object's acceleration, its w entries wd. wb (6 K, if not NULL): the object's wrench on each
 * arm's tool in its base axes (ArmsAndObject.sensors). */
static int accel(const rd_sys* S, const double* s, const double* R, const double* tau, double* ds,
                 double* wb_out) {
  const double* p = s + size_of(S) - 13;
  const double *v = p + 7, *w = p + 10;
  const double m = S->obj[0];
  double f[3], mom[3], Iw[9], tmp[9], Iww[3], rhs[3], wd[3];
  double wr[6 * RD_KMAX];
  int k, i, j, at = 0;
  for (k = 0; k < S->K; ++k) {
    const int n = S->n[k];
    const double *q = s + at, *qd = s + at + n, *B = S->base + 16 * k, *G = S->grasp + 20 * k;
    double T[16], Jm[6 * RD_NMAX], Rb[9], Rf[9], Rt[9], pt[3], tw[6], vt[3], wt[3];
    double Tgp[3], TgR[9], r[3], pg[3], Rg[9], vg[3], wxr[3], E[9], lg[3], erot[3];
    double ft[3], mt[3], fb[3], mb[3], wb[6], tnet[RD_NMAX];
    if (((rd_kin_fn)S->fk[k])(q, T) || ((rd_kin_fn)S->J[k])(q, Jm)) return 1;
    for (i = 0; i < 3; ++i)
      for (j = 0; j < 3; ++j) {
        Rb[3 * i + j] = B[4 * i + j];
        Rf[3 * i + j] = T[i + 4 * j]; /* the generated T is column-major */
        TgR[3 * i + j] = G[4 * i + j];
      }
    for (i = 0; i < 3; ++i) { /* T_world = base @ fk: position and rotation */
      pt[i] = B[4 * i] * T[12] + B[4 * i + 1] * T[13] + B[4 * i + 2] * T[14] + B[4 * i + 3];
      Tgp[i] = G[4 * i + 3];
    }
    mm3(Rb, Rf, Rt, 0);
    for (i = 0; i < 6; ++i) {
      double acc = 0.0;
      for (j = 0; j < n; ++j) acc += Jm[i + 6 * j] * qd[j];
      tw[i] = acc;
    }
    mv3(Rb, tw, vt, 0);
    mv3(Rb, tw + 3, wt, 0);
    /* _wrenches */
    mv3(R, Tgp, r, 0);
    for (i = 0; i < 3; ++i) pg[i] = p[i] + r[i];
    mm3(R, TgR, Rg, 0);
    cross3(w, r, wxr);
    for (i = 0; i < 3; ++i) vg[i] = v[i] + wxr[i];
    mm3(Rt, Rg, E, 1);
    log3(E, lg);
    mv3(Rt, lg, erot, 0);
    for (i = 0; i < 3; ++i) {
      ft[i] = G[16] * (pg[i] - pt[i]) + G[17] * (vg[i] - vt[i]);
      mt[i] = G[18] * erot[i] + G[19] * (w[i] - wt[i]);
      wr[6 * k + i] = -ft[i];
      wr[6 * k + 3 + i] = -mt[i];
    }
    /* the arm: qdd under tau + J^T w_base, w_base the object's push on the tool, base axes */
    mv3(Rb, ft, fb, 1);
    mv3(Rb, mt, mb, 1);
    for (i = 0; i < 3; ++i) {
      wb[i] = fb[i];
      wb[3 + i] = mb[i];
    }
    if (wb_out) memcpy(wb_out + 6 * k, wb, sizeof wb);
    for (j = 0; j < n; ++j) {
      double acc = 0.0;
      for (i = 0; i < 6; ++i) acc += Jm[i + 6 * j] * wb[i];
      tnet[j] = tau[at / 2 + j] + acc;
    }
    memcpy(ds + at, qd, sizeof(double) * n);
    if (((rd_fd_fn)S->fd[k])(q, qd, tnet, S->theta[k], ds + at + n)) return 1;
    at += 2 * n;
  }
  /* the object (4.12) */
  for (i = 0; i < 3; ++i) {
    double acc = 0.0;
    for (k = 0; k < S->K; ++k) acc += wr[6 * k + i];
    f[i] = m * S->obj[4 + i] + acc;
    mom[i] = 0.0;
  }
  for (k = 0; k < S->K; ++k) {
    const double* G = S->grasp + 20 * k;
    double Tgp[3] = {G[3], G[7], G[11]}, r[3], c[3];
    mv3(R, Tgp, r, 0);
    cross3(r, wr + 6 * k, c);
    for (i = 0; i < 3; ++i) mom[i] += wr[6 * k + 3 + i] + c[i];
  }
  for (i = 0; i < 3; ++i) /* Iw = R diag(I) R^T */
    for (j = 0; j < 3; ++j) tmp[3 * i + j] = R[3 * i + j] * S->obj[1 + j];
  for (i = 0; i < 3; ++i)
    for (j = 0; j < 3; ++j)
      Iw[3 * i + j] =
          tmp[3 * i] * R[3 * j] + tmp[3 * i + 1] * R[3 * j + 1] + tmp[3 * i + 2] * R[3 * j + 2];
  mv3(Iw, w, tmp, 0);
  cross3(w, tmp, Iww);
  for (i = 0; i < 3; ++i) rhs[i] = mom[i] - Iww[i];
  if (solve3(Iw, rhs, wd)) return 2;
  for (i = 0; i < 3; ++i) {
    ds[at + i] = v[i];
    ds[at + 7 + i] = f[i] / m;
    ds[at + 10 + i] = wd[i];
  }
  return 0;
}

/* deriv of ArmsAndObject.step: ds = d(state)/dt at the stacked state s (quaternion at 3..6 of
 * the object's part), torques held */
static int deriv(const rd_sys* S, const double* s, const double* tau, double* ds) {
  const int at = size_of(S) - 13;
  const double *qt = s + at + 3, *w = s + at + 10;
  double qn[4], R[9];
  int i, rc;
  double nq = qnorm(qt);
  for (i = 0; i < 4; ++i) qn[i] = qt[i] / nq;
  quat_to_R(qn, R);
  if ((rc = accel(S, s, R, tau, ds, NULL))) return rc;
  {
    double* dp = ds + at;
    double wx = w[0], wy = w[1], wz = w[2];
    /* quaternion rate (0, w) * quat / 2 */
    dp[3] = 0.5 * (-wx * qt[1] - wy * qt[2] - wz * qt[3]);
    dp[4] = 0.5 * (wx * qt[0] - wz * qt[2] + wy * qt[3]);
    dp[5] = 0.5 * (wy * qt[0] + wz * qt[1] - wx * qt[3]);
    dp[6] = 0.5 * (wz * qt[0] - wy * qt[1] + wx * qt[2]);
  }
  return 0;
}

#define RD_SMAX (13 + 2 * RD_KMAX * RD_NMAX)

/* `steps` RK4 steps of length h of ArmsAndObject.step with the torques `tau` (all arms, stacked)
 * held. x: per arm q, qd; then p (3), R (9, row-major), v (3), w (3); updated in place.
 * Returns 0, 1 (a generated function failed), 2 (singular object inertia), 3 (sizes). */
int regdyn_multi_steps(int K, const int* n, void* const* fd, void* const* fk, void* const* J,
                       const double* const* theta, const double* base, const double* grasp,
                       const double* obj, double* x, const double* tau, double h, int steps) {
  rd_sys S = {K, n, fd, fk, J, theta, base, grasp, obj};
  double s0[RD_SMAX], s1[RD_SMAX], k1[RD_SMAX], k2[RD_SMAX], k3[RD_SMAX], k4[RD_SMAX];
  int N, i, k, st, rc, arms = 0;
  if (K < 1 || K > RD_KMAX) return 3;
  for (k = 0; k < K; ++k) {
    if (n[k] < 1 || n[k] > RD_NMAX) return 3;
    arms += 2 * n[k];
  }
  N = arms + 13;
  for (st = 0; st < steps; ++st) {
    double* X = x + arms; /* p (3), R (9), v (3), w (3) */
    double qn[4], nq;
    memcpy(s0, x, sizeof(double) * arms);
    memcpy(s0 + arms, X, sizeof(double) * 3);
    R_to_quat(X + 3, s0 + arms + 3);
    memcpy(s0 + arms + 7, X + 12, sizeof(double) * 6);
    if ((rc = deriv(&S, s0, tau, k1))) return rc;
    for (i = 0; i < N; ++i) s1[i] = s0[i] + h / 2 * k1[i];
    if ((rc = deriv(&S, s1, tau, k2))) return rc;
    for (i = 0; i < N; ++i) s1[i] = s0[i] + h / 2 * k2[i];
    if ((rc = deriv(&S, s1, tau, k3))) return rc;
    for (i = 0; i < N; ++i) s1[i] = s0[i] + h * k3[i];
    if ((rc = deriv(&S, s1, tau, k4))) return rc;
    for (i = 0; i < N; ++i) s1[i] = s0[i] + h / 6 * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i]);
    memcpy(x, s1, sizeof(double) * arms);
    memcpy(X, s1 + arms, sizeof(double) * 3);
    nq = qnorm(s1 + arms + 3);
    for (i = 0; i < 4; ++i) qn[i] = s1[arms + 3 + i] / nq;
    quat_to_R(qn, X + 3);
    memcpy(X + 12, s1 + arms + 7, sizeof(double) * 6);
  }
  return 0;
}

/* ArmsAndObject.sensors at the state x (the layout of regdyn_multi_steps) under `tau`: each
 * arm's qdd (stacked, sum n) and the object's wrench on each tool in its base axes (6 K). */
int regdyn_multi_sensors(int K, const int* n, void* const* fd, void* const* fk, void* const* J,
                         const double* const* theta, const double* base, const double* grasp,
                         const double* obj, const double* x, const double* tau, double* qdd,
                         double* wb) {
  rd_sys S = {K, n, fd, fk, J, theta, base, grasp, obj};
  double s[RD_SMAX], ds[RD_SMAX];
  int k, at = 0, out = 0, rc;
  if (K < 1 || K > RD_KMAX) return 3;
  for (k = 0; k < K; ++k) {
    if (n[k] < 1 || n[k] > RD_NMAX) return 3;
    at += 2 * n[k];
  }
  memcpy(s, x, sizeof(double) * (at + 3));
  memcpy(s + at + 7, x + at + 12, sizeof(double) * 6);
  s[at + 3] = s[at + 4] = s[at + 5] = s[at + 6] = 0.0; /* the quaternion is not read */
  if ((rc = accel(&S, s, x + at + 3, tau, ds, wb))) return rc;
  at = 0;
  for (k = 0; k < K; ++k) {
    memcpy(qdd + out, ds + at + n[k], sizeof(double) * n[k]);
    out += n[k];
    at += 2 * n[k];
  }
  return 0;
}
