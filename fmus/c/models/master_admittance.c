/*
 * master_admittance.c - MasterAdmittance: eq. (8) of the paper on six axes.
 *
 *   ddx = M^-1 (fM - B dx - K x)   per axis, fM held over the step,
 *
 * advanced by the exact zero-order-hold step tw_master_admittance_step that
 * CasADi generates (fmus/dynamics). Variables: fmus/models/master_admittance.py.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#include "tw_master_dynamics.h" /* before tw_casadi_call.h: casadi_real, casadi_int */
#include "tw_casadi_call.h"
#include "tw_fmu.h"

#define N_AXES 6
#define N_STATE (2 * N_AXES)

static const uint32_t VR_M[N_AXES] = {VR_M_x, VR_M_y, VR_M_z, VR_M_rx, VR_M_ry, VR_M_rz};
static const uint32_t VR_B[N_AXES] = {VR_B_x, VR_B_y, VR_B_z, VR_B_rx, VR_B_ry, VR_B_rz};
static const uint32_t VR_K[N_AXES] = {VR_K_x, VR_K_y, VR_K_z, VR_K_rx, VR_K_ry, VR_K_rz};
static const uint32_t VR_F[N_AXES] = {VR_f_x, VR_f_y, VR_f_z, VR_f_rx, VR_f_ry, VR_f_rz};
static const uint32_t VR_X[N_AXES] = {VR_x_delta_x,  VR_x_delta_y,  VR_x_delta_z,
                                      VR_x_delta_rx, VR_x_delta_ry, VR_x_delta_rz};
static const uint32_t VR_V[N_AXES] = {VR_v_delta_x,  VR_v_delta_y,  VR_v_delta_z,
                                      VR_v_delta_rx, VR_v_delta_ry, VR_v_delta_rz};

/* Eq. (9) along one frame, translations only: xd = xDelta + xS. */
#define N_TRANSLATIONS 3
static const uint32_t VR_XS[N_TRANSLATIONS] = {VR_x_s_x, VR_x_s_y, VR_x_s_z};
static const uint32_t VR_XD[N_TRANSLATIONS] = {VR_x_d_x, VR_x_d_y, VR_x_d_z};

typedef tw_admittance_state master_state;

int tw_model_create(tw_instance *c) {
    c->model = tw_admittance_new(tw_master_admittance_step_work);
    return c->model == NULL;
}

void tw_model_destroy(tw_instance *c) {
    tw_admittance_free(c->model);
    c->model = NULL;
}

int tw_model_check(const tw_instance *c, char *msg, size_t msg_len) {
    for (int i = 0; i < N_AXES; ++i) {
        const double m = c->real[VR_M[i]], b = c->real[VR_B[i]], k = c->real[VR_K[i]];
        if (!(m > 0.0)) {
            snprintf(msg, msg_len, "%s must be > 0, got %g", TW_VARS[VR_M[i]].name, m);
            return 1;
        }
        if (b < 0.0) {
            snprintf(msg, msg_len, "%s must be >= 0, got %g", TW_VARS[VR_B[i]].name, b);
            return 1;
        }
        if (k < 0.0) {
            snprintf(msg, msg_len, "%s must be >= 0, got %g", TW_VARS[VR_K[i]].name, k);
            return 1;
        }
        if (b == 0.0 && k == 0.0) {
            snprintf(msg, msg_len,
                     "%s and %s are both 0: eq. (8) needs damping or stiffness, or the "
                     "handle drifts",
                     TW_VARS[VR_B[i]].name, TW_VARS[VR_K[i]].name);
            return 1;
        }
    }
    return 0;
}

static void write_outputs(tw_instance *c, const double x[N_STATE]) {
    for (int i = 0; i < N_AXES; ++i) {
        c->real[VR_X[i]] = x[i];
        c->real[VR_V[i]] = x[N_AXES + i];
    }
    for (int i = 0; i < N_TRANSLATIONS; ++i) c->real[VR_XD[i]] = x[i] + c->real[VR_XS[i]];
}

int tw_model_initialize(tw_instance *c, char *msg, size_t msg_len) {
    (void)msg;
    (void)msg_len;
    master_state *s = c->model;
    for (int i = 0; i < N_STATE; ++i) s->x[i] = 0.0;
    write_outputs(c, s->x);
    return 0;
}

int tw_model_step(tw_instance *c, double t, double h, char *msg, size_t msg_len) {
    (void)t;
    master_state *s = c->model;
    double f[N_AXES], m[N_AXES], b[N_AXES], k[N_AXES], x_next[N_STATE];
    for (int i = 0; i < N_AXES; ++i) {
        f[i] = c->real[VR_F[i]];
        m[i] = c->real[VR_M[i]];
        b[i] = c->real[VR_B[i]];
        k[i] = c->real[VR_K[i]];
    }
    tw_casadi_work *w = &s->work;
    w->arg[0] = s->x;
    w->arg[1] = f;
    w->arg[2] = m;
    w->arg[3] = b;
    w->arg[4] = k;
    w->arg[5] = &h;
    w->res[0] = x_next;
    if (tw_master_admittance_step(w->arg, w->res, w->iw, w->w, 0) != 0) {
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
