/*
 * The master arms' damped least-squares step and joint servo, for the 1 kHz loop.
 *
 * The maths is documented in Python where it is used (sides/master/kinematics.py,
 * DlsStep; sides/master/inner_loop.py, TrackingIk and JointServo); this file is the
 * same arithmetic on the arrays in place, so that one tick costs one call instead of
 * some thirty numpy calls of ~1 us each. For each block b (one arm: m task rows, n
 * joints), with J_b its rows and columns of the Jacobian, e_b its task error:
 *
 *     dq = J^T (J J^T + lambda^2 I)^-1 e  +  (I - J^+ J) k (q_rest - q),   J^+ = J^T (J J^T)^-1
 *
 * both inverses by Cholesky factorizations; in the projection, pivots below rank_tol2
 * are clamped there (as MuJoCo's mju_cholFactor does). Joints at a limit (within
 * stall) that dq pushes beyond it get their columns and their pull zeroed and the step
 * is solved again, until none does; then the block is scaled so that no joint moves
 * more than max_step.
 */
#include "tw_master_ik.h"

#include <math.h>
#include <string.h>

/* Below this angle the rotation vector's factor is its series: defined by the build from
 * sides.master.poses.SMALL_ANGLE_RAD (sides/master/native.py). */
#ifndef TW_SMALL_ANGLE_RAD
#error "TW_SMALL_ANGLE_RAD must be defined by the build"
#endif

/* Cholesky factor of the n x n matrix a (row-major) in place: a = L L^T, L lower. */
static void chol_factor(double *a, int n, double mindiag) {
    for (int j = 0; j < n; j++) {
        double t = a[j * n + j];
        for (int k = 0; k < j; k++) t -= a[j * n + k] * a[j * n + k];
        if (t < mindiag) t = mindiag;
        double d = sqrt(t);
        a[j * n + j] = d;
        for (int i = j + 1; i < n; i++) {
            double s = a[i * n + j];
            for (int k = 0; k < j; k++) s -= a[i * n + k] * a[j * n + k];
            a[i * n + j] = s / d;
        }
    }
}

/* x = (L L^T)^-1 b for the factor L of chol_factor (x and b may not alias). */
static void chol_solve(const double *l, int n, const double *b, double *x) {
    for (int i = 0; i < n; i++) {
        double s = b[i];
        for (int k = 0; k < i; k++) s -= l[i * n + k] * x[k];
        x[i] = s / l[i * n + i];
    }
    for (int i = n - 1; i >= 0; i--) {
        double s = x[i];
        for (int k = i + 1; k < n; k++) s -= l[k * n + i] * x[k];
        x[i] = s / l[i * n + i];
    }
}

/* dq = J^T ((J J^T + lambda^2 I)^-1 e - (J J^T)^-1 J p) + p, J of m rows and n columns. */
static void solve(const tw_dls_t *s, int m, int n, const double jac[TW_MAX_ROWS][TW_MAX_COLS],
                  const double *e, const double *pull, double *dq) {
    double a[TW_MAX_ROWS * TW_MAX_ROWS], damped[TW_MAX_ROWS * TW_MAX_ROWS];
    double j_pull[TW_MAX_ROWS], y[TW_MAX_ROWS], z[TW_MAX_ROWS];
    for (int i = 0; i < m; i++) {
        for (int k = 0; k <= i; k++) {
            double v = 0.0;
            for (int j = 0; j < n; j++) v += jac[i][j] * jac[k][j];
            a[i * m + k] = a[k * m + i] = v;
        }
        double v = 0.0;
        for (int j = 0; j < n; j++) v += jac[i][j] * pull[j];
        j_pull[i] = v;
    }
    memcpy(damped, a, sizeof(double) * (size_t)(m * m));
    for (int i = 0; i < m; i++) damped[i * m + i] += s->damping2;
    chol_factor(damped, m, s->rank_tol2);
    chol_factor(a, m, s->rank_tol2);
    chol_solve(damped, m, e, y);
    chol_solve(a, m, j_pull, z);
    for (int j = 0; j < n; j++) {
        double v = pull[j];
        for (int i = 0; i < m; i++) v += jac[i][j] * (y[i] - z[i]);
        dq[j] = v;
    }
}

int tw_dls_step(const tw_dls_t *s, const double *jac, const double *e, const double *q,
                double *dq) {
    const int m = s->rows, n = s->cols;
    int near_limit = 0;
    for (int b = 0; b < s->blocks; b++) {
        const int c0 = b * n;
        double jb[TW_MAX_ROWS][TW_MAX_COLS], jf[TW_MAX_ROWS][TW_MAX_COLS];
        double pull[TW_MAX_COLS], pf[TW_MAX_COLS];
        int free_[TW_MAX_COLS];
        const double *qb = q + c0, *lo = s->lower + c0, *hi = s->upper + c0;
        double *dqb = dq + c0;
        for (int i = 0; i < m; i++) {
            const double *row = jac + (size_t)(b * s->block_rows + i) * (size_t)s->ld
                                + s->col0 + c0;
            for (int j = 0; j < n; j++) jb[i][j] = row[j];
        }
        for (int j = 0; j < n; j++) {
            pull[j] = s->null_gain * (s->rest[c0 + j] - qb[j]);
            free_[j] = 1;
        }
        solve(s, m, n, (const double(*)[TW_MAX_COLS])jb, e + b * m, pull, dqb);
        for (int round = 0; round < n; round++) {
            int blocked = 0;
            for (int j = 0; j < n; j++) {
                if (!free_[j]) continue;
                int at_lower = qb[j] <= lo[j] + s->stall, at_upper = qb[j] >= hi[j] - s->stall;
                if ((at_lower && dqb[j] < 0.0) || (at_upper && dqb[j] > 0.0)) {
                    free_[j] = 0;
                    blocked = 1;
                }
            }
            if (!blocked) break;
            for (int i = 0; i < m; i++)
                for (int j = 0; j < n; j++) jf[i][j] = free_[j] ? jb[i][j] : 0.0;
            for (int j = 0; j < n; j++) pf[j] = free_[j] ? pull[j] : 0.0;
            solve(s, m, n, (const double(*)[TW_MAX_COLS])jf, e + b * m, pf, dqb);
            for (int j = 0; j < n; j++)
                if (!free_[j]) dqb[j] = 0.0;
        }
        double largest = 0.0;
        for (int j = 0; j < n; j++) {
            double a = fabs(dqb[j]);
            if (a > largest) largest = a;
        }
        if (largest > s->max_step) {
            double k = s->max_step / largest;
            for (int j = 0; j < n; j++) dqb[j] *= k;
        }
        for (int j = 0; j < n; j++) {
            double next = qb[j] + dqb[j];
            if (next < lo[j] + s->stall || next > hi[j] - s->stall) near_limit = 1;
        }
    }
    return near_limit;
}

/* The unit quaternion (w >= 0) of a row-major rotation matrix (Shepperd's method). */
static void quat_from_matrix(const double *m, double *q) {
    double trace = m[0] + m[4] + m[8], s;
    if (trace > 0.0) {
        s = 2.0 * sqrt(trace + 1.0);
        q[0] = 0.25 * s, q[1] = (m[7] - m[5]) / s, q[2] = (m[2] - m[6]) / s, q[3] = (m[3] - m[1]) / s;
    } else if (m[0] > m[4] && m[0] > m[8]) {
        s = 2.0 * sqrt(1.0 + m[0] - m[4] - m[8]);
        q[0] = (m[7] - m[5]) / s, q[1] = 0.25 * s, q[2] = (m[1] + m[3]) / s, q[3] = (m[2] + m[6]) / s;
    } else if (m[4] > m[8]) {
        s = 2.0 * sqrt(1.0 + m[4] - m[0] - m[8]);
        q[0] = (m[2] - m[6]) / s, q[1] = (m[1] + m[3]) / s, q[2] = 0.25 * s, q[3] = (m[5] + m[7]) / s;
    } else {
        s = 2.0 * sqrt(1.0 + m[8] - m[0] - m[4]);
        q[0] = (m[3] - m[1]) / s, q[1] = (m[2] + m[6]) / s, q[2] = (m[5] + m[7]) / s, q[3] = 0.25 * s;
    }
    double k = 1.0 / sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
    if (q[0] < 0.0) k = -k;
    for (int i = 0; i < 4; i++) q[i] *= k;
}

/* r = log(a (x) b^*), the shortest rotation vector (sides/master/scalar.py, quat_error). */
static void quat_error(const double *a, const double *b, double *r) {
    double w = a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3];
    double x = -a[0] * b[1] + a[1] * b[0] - a[2] * b[3] + a[3] * b[2];
    double y = -a[0] * b[2] + a[1] * b[3] + a[2] * b[0] - a[3] * b[1];
    double z = -a[0] * b[3] - a[1] * b[2] + a[2] * b[1] + a[3] * b[0];
    double k = 1.0 / sqrt(w * w + x * x + y * y + z * z);
    if (w < 0.0) k = -k;
    w *= k, x *= k, y *= k, z *= k;
    double s = sqrt(x * x + y * y + z * z), factor;
    if (s < TW_SMALL_ANGLE_RAD)
        factor = (2.0 / w) * (1.0 - s * s / (3.0 * w * w));
    else
        factor = 2.0 * atan2(s, w) / s;
    r[0] = factor * x, r[1] = factor * y, r[2] = factor * z;
}

int tw_track_step(const tw_track_t *t) {
    const tw_dls_t *s = t->dls;
    const int m = s->rows, n = s->cols;
    for (int b = 0; b < s->blocks; b++) {
        const double *target = t->target + 7 * b, *p = t->pos[b];
        double *e = t->e + b * m;
        for (int i = 0; i < 3; i++) e[i] = target[i] - p[i];
        if (m == 6) {
            double q[4];
            quat_from_matrix(t->rot[b], q);
            quat_error(target + 3, q, e + 3);
        }
        for (int i = 0; i < m; i++) {
            const double *row = t->jac + (size_t)(b * s->block_rows + i) * (size_t)s->ld
                                + s->col0 + b * n;
            double v = 0.0;
            for (int j = 0; j < n; j++) v += row[j] * (t->q_des[b * n + j] - t->q[b * n + j]);
            e[i] -= v;
        }
    }
    int near_limit = tw_dls_step(s, t->jac, t->e, t->q_des, t->dq);
    const int total = s->blocks * n;
    for (int j = 0; j < total; j++) {
        double v = t->q_des[j] + t->dq[j];
        if (v < s->lower[j]) v = s->lower[j];
        if (v > s->upper[j]) v = s->upper[j];
        t->q_des[j] = v;
    }
    return near_limit;
}

void tw_servo(const tw_servo_t *s) {
    for (int j = 0; j < s->n; j++) {
        double tau = s->kp[j] * (s->q_des[j] - s->q[j]) - s->kd[j] * s->qd[j] + s->bias[j];
        if (tau > s->limit[j]) tau = s->limit[j];
        if (tau < -s->limit[j]) tau = -s->limit[j];
        s->ctrl[j] = tau;
    }
}

void tw_frames(const tw_frames_t *f) {
    for (int b = 0; b < f->blocks; b++) {
        double *out = f->out + TW_FRAME_SIZE * b;
        for (int i = 0; i < 3; i++) out[i] = f->pos[b][i];
        quat_from_matrix(f->rot[b], out + 3);
        for (int i = 0; i < 6; i++) {
            const double *row = f->jac[b] + (size_t)i * (size_t)f->nv;
            double v = 0.0;
            for (int j = 0; j < f->nv; j++) v += row[j] * f->qvel[j];
            out[7 + i] = v;
        }
    }
}

static void cross(const double *a, const double *b, double *r) {
    r[0] = a[1] * b[2] - a[2] * b[1];
    r[1] = a[2] * b[0] - a[0] * b[2];
    r[2] = a[0] * b[1] - a[1] * b[0];
}

void tw_wrenches(const tw_wrenches_t *w) {
    for (int b = 0; b < w->blocks; b++) {
        const double *r = w->mount_rot[b], *fs = w->force[b], *ts = w->torque[b];
        const double *g = w->weight[b];
        double *f = w->out + 6 * b, *tau = f + 3;
        double lever_c[3], lever_h[3], c_x_w[3], h_x_f[3];
        for (int i = 0; i < 3; i++) {
            lever_c[i] = w->com[b][i] - w->mount[b][i];
            lever_h[i] = w->grip[b][i] - w->mount[b][i];
            f[i] = -(r[3 * i] * fs[0] + r[3 * i + 1] * fs[1] + r[3 * i + 2] * fs[2]) - g[i];
        }
        cross(lever_c, g, c_x_w);
        cross(lever_h, f, h_x_f);
        for (int i = 0; i < 3; i++)
            tau[i] = -(r[3 * i] * ts[0] + r[3 * i + 1] * ts[1] + r[3 * i + 2] * ts[2]) - c_x_w[i]
                     - h_x_f[i];
    }
}
