/*
 * slave_admittance.c - SlaveAdmittance: eq. (4) of the paper on six axes.
 *
 *   M ddr + B dr = f,   f = f_meas + f_ref   (held over the step),
 *
 * M the diagonal parameters or the apparent inertia Lambda of eq. (7) given as
 * 21 inputs (upper triangle, row-major), checked positive definite each step by
 * a Cholesky factorization; advanced by the exact zero-order-hold step
 * tw_slave_admittance_step that CasADi generates (fmus/dynamics).
 * Variables: fmus/models/slave_admittance.py.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#include "tw_slave_dynamics.h" /* before tw_casadi_call.h: casadi_real, casadi_int */
#include "tw_casadi_call.h"
#include "tw_fmu.h"

#define N_AXES 6
#define N_STATE (2 * N_AXES)
#define N_UPPER (N_AXES * (N_AXES + 1) / 2)

static const uint32_t VR_M[N_AXES] = {VR_M_x, VR_M_y, VR_M_z, VR_M_rx, VR_M_ry, VR_M_rz};
static const uint32_t VR_B[N_AXES] = {VR_B_x, VR_B_y, VR_B_z, VR_B_rx, VR_B_ry, VR_B_rz};
static const uint32_t VR_FM[N_AXES] = {VR_f_meas_x,  VR_f_meas_y,  VR_f_meas_z,
                                       VR_f_meas_rx, VR_f_meas_ry, VR_f_meas_rz};
static const uint32_t VR_FR[N_AXES] = {VR_f_ref_x,  VR_f_ref_y,  VR_f_ref_z,
                                       VR_f_ref_rx, VR_f_ref_ry, VR_f_ref_rz};
static const uint32_t VR_L[N_UPPER] = {
    VR_Lambda_11, VR_Lambda_12, VR_Lambda_13, VR_Lambda_14, VR_Lambda_15, VR_Lambda_16,
    VR_Lambda_22, VR_Lambda_23, VR_Lambda_24, VR_Lambda_25, VR_Lambda_26, VR_Lambda_33,
    VR_Lambda_34, VR_Lambda_35, VR_Lambda_36, VR_Lambda_44, VR_Lambda_45, VR_Lambda_46,
    VR_Lambda_55, VR_Lambda_56, VR_Lambda_66};
static const uint32_t VR_R[N_AXES] = {VR_r_x, VR_r_y, VR_r_z, VR_r_rx, VR_r_ry, VR_r_rz};
static const uint32_t VR_RD[N_AXES] = {VR_rdot_x,  VR_rdot_y,  VR_rdot_z,
                                       VR_rdot_rx, VR_rdot_ry, VR_rdot_rz};

typedef tw_admittance_state slave_state;

int tw_model_create(tw_instance *c) {
    c->model = tw_admittance_new(tw_slave_admittance_step_work);
    return c->model == NULL;
}

void tw_model_destroy(tw_instance *c) {
    tw_admittance_free(c->model);
    c->model = NULL;
}

int tw_model_check(const tw_instance *c, char *msg, size_t msg_len) {
    const bool from_input = c->boolean[VR_inertia_from_input];
    for (int i = 0; i < N_AXES; ++i) {
        const double m = c->real[VR_M[i]], b = c->real[VR_B[i]];
        if (!from_input && !(m > 0.0)) {
            snprintf(msg, msg_len, "%s must be > 0, got %g", TW_VARS[VR_M[i]].name, m);
            return 1;
        }
        if (!(b > 0.0)) {
            snprintf(msg, msg_len,
                     "%s must be > 0, got %g: eq. (4) has no stiffness, so without damping "
                     "the hand drifts",
                     TW_VARS[VR_B[i]].name, b);
            return 1;
        }
    }
    return 0;
}

/* The inertia of this step as its upper triangle; 0 if positive definite. */
static int inertia(const tw_instance *c, double upper[N_UPPER], char *msg, size_t msg_len) {
    if (!c->boolean[VR_inertia_from_input]) {
        for (int i = 0, n = 0; i < N_AXES; ++i)
            for (int j = i; j < N_AXES; ++j, ++n) upper[n] = i == j ? c->real[VR_M[i]] : 0.0;
        return 0;
    }
    double a[N_AXES][N_AXES];
    for (int i = 0, n = 0; i < N_AXES; ++i)
        for (int j = i; j < N_AXES; ++j, ++n) {
            upper[n] = c->real[VR_L[n]];
            a[i][j] = a[j][i] = upper[n];
        }
    /* Cholesky A = L L^T: A is positive definite iff every pivot is > 0. */
    for (int j = 0; j < N_AXES; ++j) {
        double d = a[j][j];
        for (int k = 0; k < j; ++k) d -= a[j][k] * a[j][k];
        if (!(d > 0.0)) {
            snprintf(msg, msg_len,
                     "Lambda (eq. 7) is not positive definite at t = %g (pivot %d is %g)",
                     c->time, j + 1, d);
            return 1;
        }
        a[j][j] = sqrt(d);
        for (int i = j + 1; i < N_AXES; ++i) {
            double v = a[i][j];
            for (int k = 0; k < j; ++k) v -= a[i][k] * a[j][k];
            a[i][j] = v / a[j][j];
        }
    }
    return 0;
}

static void write_outputs(tw_instance *c, const double x[N_STATE]) {
    for (int i = 0; i < N_AXES; ++i) {
        c->real[VR_R[i]] = x[i];
        c->real[VR_RD[i]] = x[N_AXES + i];
    }
}

int tw_model_initialize(tw_instance *c, char *msg, size_t msg_len) {
    (void)msg;
    (void)msg_len;
    slave_state *s = c->model;
    for (int i = 0; i < N_STATE; ++i) s->x[i] = 0.0;
    write_outputs(c, s->x);
    return 0;
}

int tw_model_step(tw_instance *c, double t, double h, char *msg, size_t msg_len) {
    slave_state *s = c->model;
    double f[N_AXES], b[N_AXES], upper[N_UPPER], x_next[N_STATE];
    if (inertia(c, upper, msg, msg_len) != 0) return 1;
    for (int i = 0; i < N_AXES; ++i) {
        f[i] = c->real[VR_FM[i]] + c->real[VR_FR[i]];
        b[i] = c->real[VR_B[i]];
    }
    tw_casadi_work *w = &s->work;
    w->arg[0] = s->x;
    w->arg[1] = f;
    w->arg[2] = upper;
    w->arg[3] = b;
    w->arg[4] = &h;
    w->res[0] = x_next;
    if (tw_slave_admittance_step(w->arg, w->res, w->iw, w->w, 0) != 0) {
        snprintf(msg, msg_len, "the generated step failed");
        return 1;
    }
    for (int i = 0; i < N_STATE; ++i) {
        if (!isfinite(x_next[i])) {
            snprintf(msg, msg_len, "the state became non-finite at t = %g", t + h);
            return 1;
        }
        s->x[i] = x_next[i];
    }
    write_outputs(c, s->x);
    return 0;
}
